<?xml version="1.0"?>
<!--
  uav_energy_meter: power terms integrated at the simulation rate (120 Hz), in JSBSim's units
  (ft lbf / s and ft lbf); flight_sim.jsbsim_boundary converts them to W and J.

  Contract
    inputs:   propulsion/engine[0]/thrust-lbs, velocities/u-aero-fps, velocities/vt-fps,
              forces/fwx-aero-lbs (drag, positive), aero/force/D_brake (the aircraft's speed-brake drag force),
              propulsion/engine[0]/propeller-power-ftlbps (the power the propeller absorbs).
    outputs:  energy/thrust-power-ftlbps   thrust vector . air-relative velocity = T u_aero
                                           (= T V cos(alpha) cos(beta): the thrust line is body x)
              energy/drag-power-ftlbps     D V with D = forces/fwx-aero-lbs (JSBSim reports drag as a positive wind-axis x force; all aerodynamic drag, brake included)
              energy/brake-power-ftlbps    D_brake V (the brake's share of the drag power)
              energy/thrust-positive-power-ftlbps  max(T u_aero, 0): the thrust power's positive part,
                                           the work the propulsion supplies (a windmilling propeller
                                           at closed throttle brakes: T u_aero < 0, which the net
                                           thrust work counts against what the motor supplied)
              energy/shaft-power-ftlbps    power the propeller absorbs from the shaft
              energy/*-ftlb                their time integrals (trapezoidal); read them at the start
                                           and the end of a flight and take the difference.
-->
<system name="uav_energy_meter">

  <channel name="energy meter">
    <fcs_function name="energy/thrust-power-ftlbps">
      <function> <product> <property> propulsion/engine[0]/thrust-lbs </property> <property> velocities/u-aero-fps </property> </product> </function>
    </fcs_function>
    <fcs_function name="energy/drag-power-ftlbps">
      <function> <product> <property> forces/fwx-aero-lbs </property> <property> velocities/vt-fps </property> </product> </function>
    </fcs_function>
    <fcs_function name="energy/brake-power-ftlbps">
      <function> <product> <property> aero/force/D_brake </property> <property> velocities/vt-fps </property> </product> </function>
    </fcs_function>
    <fcs_function name="energy/shaft-power-ftlbps">
      <function> <property> propulsion/engine[0]/propeller-power-ftlbps </property> </function>
    </fcs_function>
    <fcs_function name="energy/thrust-positive-power-ftlbps">
      <function> <max> <property> energy/thrust-power-ftlbps </property> <value> 0 </value> </max> </function>
    </fcs_function>
    <pid name="energy/thrust-ftlb"> <input> energy/thrust-power-ftlbps </input> <kp> 0 </kp> <ki type="trapezoidal"> 1 </ki> <kd> 0 </kd> </pid>
    <pid name="energy/drag-ftlb"> <input> energy/drag-power-ftlbps </input> <kp> 0 </kp> <ki type="trapezoidal"> 1 </ki> <kd> 0 </kd> </pid>
    <pid name="energy/brake-ftlb"> <input> energy/brake-power-ftlbps </input> <kp> 0 </kp> <ki type="trapezoidal"> 1 </ki> <kd> 0 </kd> </pid>
    <pid name="energy/shaft-ftlb"> <input> energy/shaft-power-ftlbps </input> <kp> 0 </kp> <ki type="trapezoidal"> 1 </ki> <kd> 0 </kd> </pid>
    <pid name="energy/thrust-positive-ftlb"> <input> energy/thrust-positive-power-ftlbps </input> <kp> 0 </kp> <ki type="trapezoidal"> 1 </ki> <kd> 0 </kd> </pid>
  </channel>
</system>
