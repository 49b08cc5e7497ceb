<?xml version="1.0"?>
<!--
  paper_uav brushless DC motor (JSBSim brushless_dc_motor, three-constant motor model).

  Sizing: a 6S (25.2 V) outrunner driving a 0.5 m propeller to about 60 N static thrust at about
  5800 RPM (about 1.4 kW). Kv = 300 RPM/V gives 7560 RPM unloaded; R = 0.08 ohm gives a stall
  current of 315 A and a stall torque of Kt * I = (60 / (2 pi 300)) * 315 = 10 N m, so the torque
  still available at 5800 RPM (the torque falls linearly to 0 at Kv * V) is about 2.4 N m.

  Why brushless_dc_motor and not electric_engine: the simple electric_engine does not trim from
  0 RPM (measured with jsbsim 1.3.3).

  Limitation (read in JSBSim 1.3.3's FGBrushLessDCMotor.cpp): the model takes the absolute value
  of the propeller torque, so it does not regenerate faithfully when the propeller windmills.
  uavrelay computes electrical power itself from the same three constants (Kv, R, I0), which are
  repeated as uav/motor-* properties in paper_uav.xml (keep them equal to the values here).
-->
<brushless_dc_motor name="paper_uav_motor">
  <velocityconstant> 300.0 </velocityconstant>   <!-- Kv [RPM/V] -->
  <coilresistance> 0.08 </coilresistance>        <!-- R [ohm] -->
  <noloadcurrent> 1.0 </noloadcurrent>           <!-- I0 [A] -->
  <maxvolts> 25.2 </maxvolts>                    <!-- 6S LiPo, full charge [V] -->
  <deceleration_factor> 1.0 </deceleration_factor>
</brushless_dc_motor>
