<?xml version="1.0"?>
<!--
  Aerosonde brushless DC motor for JSBSim's brushless_dc_motor (FGBrushLessDCMotor,
  "three-constant" motor model: Kv, Rm, I0).

  Source: R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and Practice",
  Princeton University Press, 2012, supplement "Propeller thrust and torque" (T. McLain,
  the uavbook.byu.edu addendum to chapter 4, as used in the book's mavsim parameter file
  aerosonde_parameters.py):
    K_V     = 145 RPM/V                  (datasheet value quoted there)
    R_motor = 0.042 ohm
    i0      = 1.5 A                      (no-load, zero-torque current)
    V_max   = 3.7 V * 12 cells = 44.4 V  (12S lithium battery)
  The book's original chapter-4 model (k_motor = 80, S_prop = 0.2027 m^2) is not a motor and
  cannot windmill; the addendum's motor + propeller model replaces it here.

  JSBSim's simpler electric_engine is NOT used: it does not trim from 0 RPM (measured with
  jsbsim 1.3.3). Note that FGBrushLessDCMotor computes the current from |propeller torque|, so
  it never reports a negative (regenerating) current; the energy meter handles the sign.

  Trim stiffness: jsbsim 1.3.3 implements Drela's model, I = (V - RPM/Kv)/R, torque
  (I - I0)/Kv. Its back-EMF damping dQ/domega = 1/(Kv^2 R) = Kt^2/R = 0.103 N m s (Kt = 0.0659
  N m/A) is stiff; JSBSim's trim marches the propeller RPM with explicit Euler steps of 0.5 s
  (FGPropulsion::GetSteadyState), stable only if 0.5 s x 0.106 N m s / I_prop < 2, i.e.
  I_prop > 0.027 kg m^2. See Engines/aerosonde_prop.xml for how the propeller satisfies that.
-->
<brushless_dc_motor name="aerosonde_motor">
  <velocityconstant> 145.0 </velocityconstant>           <!-- K_V [RPM/V], B&M addendum -->
  <coilresistance unit="OHMS"> 0.042 </coilresistance>   <!-- R_motor [ohm], B&M addendum -->
  <noloadcurrent unit="AMPERES"> 1.5 </noloadcurrent>    <!-- i0 [A], B&M addendum -->
  <maxvolts unit="VOLTS"> 44.4 </maxvolts>               <!-- 12 cells x 3.7 V, B&M addendum -->
</brushless_dc_motor>
