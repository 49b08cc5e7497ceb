<?xml version="1.0"?>
<!--
  uav_actuators: control surfaces, throttle and speed brake of the uavrelay fixed-wings.

  Contract
    inputs:   ap/engaged (0: the pilot/trim commands fcs/*-cmd-norm act; 1: the autopilot's
              ap/*-out-norm act), fcs/elevator-cmd-norm, fcs/pitch-trim-cmd-norm (always added:
              JSBSim's trim writes it), fcs/aileron-cmd-norm, fcs/rudder-cmd-norm,
              fcs/throttle-cmd-norm[0], fcs/speedbrake-cmd-norm, ap/elevator-out-norm,
              ap/aileron-out-norm, ap/rudder-out-norm, ap/throttle-out-norm, ap/brake-out-norm.
    airframe constants (declared by the aircraft file): uav/elevator-max-rad,
              uav/aileron-max-rad, uav/rudder-max-rad.
    outputs:  fcs/elevator-pos-rad, fcs/left-aileron-pos-rad, fcs/rudder-pos-rad,
              fcs/throttle-pos-norm[0], fcs/speedbrake-pos-norm.
  Servos: first-order lag 20 rad/s and rate limit 4 (normalised units) per second; the speed
  brake moves at 2 per second; the throttle (an ESC) is not lagged here (the motor's and
  propeller's own dynamics are in JSBSim's propulsion model).
-->
<system name="uav_actuators">
  <property value="0"> ap/engaged </property>

  <channel name="elevator">
    <switch name="fcs/elevator-source-norm">
      <default value="fcs/elevator-cmd-norm"/>
      <test value="ap/elevator-out-norm"> ap/engaged == 1 </test>
    </switch>
    <fcs_function name="fcs/elevator-demand-norm">
      <function> <sum> <property> fcs/elevator-source-norm </property> <property> fcs/pitch-trim-cmd-norm </property> </sum> </function>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </fcs_function>
    <actuator name="fcs/elevator-actuator-norm">
      <input> fcs/elevator-demand-norm </input>
      <lag> 20 </lag>
      <rate_limit> 4 </rate_limit>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </actuator>
    <fcs_function name="fcs/elevator-pos-rad-calc">
      <function> <product> <property> fcs/elevator-actuator-norm </property> <property> uav/elevator-max-rad </property> </product> </function>
      <output> fcs/elevator-pos-rad </output>
    </fcs_function>
  </channel>

  <channel name="aileron">
    <switch name="fcs/aileron-source-norm">
      <default value="fcs/aileron-cmd-norm"/>
      <test value="ap/aileron-out-norm"> ap/engaged == 1 </test>
    </switch>
    <actuator name="fcs/aileron-actuator-norm">
      <input> fcs/aileron-source-norm </input>
      <lag> 20 </lag>
      <rate_limit> 4 </rate_limit>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </actuator>
    <fcs_function name="fcs/aileron-pos-rad-calc">
      <function> <product> <property> fcs/aileron-actuator-norm </property> <property> uav/aileron-max-rad </property> </product> </function>
      <output> fcs/left-aileron-pos-rad </output>
    </fcs_function>
  </channel>

  <channel name="rudder">
    <switch name="fcs/rudder-source-norm">
      <default value="fcs/rudder-cmd-norm"/>
      <test value="ap/rudder-out-norm"> ap/engaged == 1 </test>
    </switch>
    <actuator name="fcs/rudder-actuator-norm">
      <input> fcs/rudder-source-norm </input>
      <lag> 20 </lag>
      <rate_limit> 4 </rate_limit>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </actuator>
    <fcs_function name="fcs/rudder-pos-rad-calc">
      <function> <product> <property> fcs/rudder-actuator-norm </property> <property> uav/rudder-max-rad </property> </product> </function>
      <output> fcs/rudder-pos-rad </output>
    </fcs_function>
  </channel>

  <channel name="throttle and speed brake">
    <switch name="fcs/throttle-source-norm">
      <default value="fcs/throttle-cmd-norm[0]"/>
      <test value="ap/throttle-out-norm"> ap/engaged == 1 </test>
      <clipto> <min> 0 </min> <max> 1 </max> </clipto>
      <output> fcs/throttle-pos-norm[0] </output>
    </switch>
    <switch name="fcs/speedbrake-source-norm">
      <default value="fcs/speedbrake-cmd-norm"/>
      <test value="ap/brake-out-norm"> ap/engaged == 1 </test>
    </switch>
    <actuator name="fcs/speedbrake-actuator-norm">
      <input> fcs/speedbrake-source-norm </input>
      <lag> 20 </lag>
      <rate_limit> 2 </rate_limit>
      <clipto> <min> 0 </min> <max> 1 </max> </clipto>
      <output> fcs/speedbrake-pos-norm </output>
    </actuator>
  </channel>
</system>
