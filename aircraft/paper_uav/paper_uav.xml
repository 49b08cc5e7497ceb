<?xml version="1.0"?>
<!--
  paper_uav: a 10 kg electric fixed-wing whose drag polar reproduces the paper's propulsion
  model (Zeng & Zhang 2017 eq. (7), c1 = 9.26e-4 kg/m, c2 = 2250 kg m^3/s^4) at the flight
  altitude's air density. Written for uavrelay; not a real aircraft.

  Derivation (level flight, lift L = W = m g, drag D = qbar S (CD0 + K CL^2), CL = W / (qbar S),
  qbar = rho V^2 / 2):
      D V = (rho S CD0 / 2) V^3 + (2 K W^2 / (rho S)) / V   =   c1 V^3 + c2 / V
  so  CD0 = 2 c1 / (rho S),   K = c2 rho S / (2 W^2).
  Density: JSBSim's 1976 standard atmosphere at 588 m above mean sea level (the scenario home's
  488 m plus the paper's H = 100 m): rho = 1.157343 kg/m^3 (atmosphere/rho-slugs_ft3 = 0.00224562,
  read from jsbsim 1.3.3). W = 10 kg * 9.81 m/s^2 = 98.1 N (the paper's g; JSBSim's effective
  gravity at the home latitude 47.4 deg is 9.807 m/s^2, within 0.04 %).
  With S = 1.8 m^2:  CD0 = 2 * 9.26e-4 / (1.157343 * 1.8) = 8.890e-4
                     K   = 2250 * 1.157343 * 1.8 / (2 * 98.1^2) = 0.24353
  Span 1.7 m: aspect ratio b^2 / S = 1.61, Oswald factor 1 / (pi AR K) = 0.81.

  Finding (documented, not tuned away): the paper's c1, c2 force an odd airframe. CD0 below 1e-3
  is about 20 times less than any real airframe (a clean sailplane has about 0.01), and with a
  wing loading of 54.5 N/m^2 (needed for the plans' slow loops: stall at 8.2 m/s with CLmax 1.4)
  the induced drag fixes an aspect ratio near 1.6.

  Lift: CL = CL0 + CLalpha alpha up to CLmax = 1.405 at alpha = 0.33 rad, then a stall break.
  CLalpha = 3.5 /rad is chosen (a real AR 1.6 wing has about 2.2 /rad; the higher slope keeps the
  stall angle below 20 deg so that the thrust line's share of lift stays moderate).
  With a fixed thrust line along body x the thrust's share of lift at high angle of attack is an
  installation effect that shifts the apparent c1, c2 seen in thrust power: reported, not tuned.

  Speed brake: a drag increment CD = uav/cd-brake-max * fcs/speedbrake-pos-norm (0.25 at full
  deflection: 4 m/s^2 of deceleration at 15 m/s); its force is aero/force/D_brake so that the
  energy meter can log the power it dissipates. The propeller's tables include the windmilling
  region (negative thrust at high advance ratio), a second, weaker brake at closed throttle.

  Stability: the pitch damping of this large-chord wing must stay within what JSBSim's 120 Hz
  integration handles (a prototype with strong damping and small Iyy diverged):
  the pitch-rate eigenvalue is about rho V S c^2 |Cmq| / (4 Iyy) = 1.45 V [1/s] here, i.e.
  0.48 per step at 40 m/s and dt = 1/120 s (JSBSim integrates rotational rates with
  rectangular Euler, stable below 2). Roll: rho V S b^2 |Clp| / (4 Ixx) = 0.5 V [1/s].

  Structural limits (documented, not modelled): load factor +4 / -2 g, VNE 40 m/s.

  Contact points on the nose, tail and both wing tips so that touching the ground
  is detected as a crash instead of producing NaN.

  Parameters the Python side reads (flight_sim.jsbsim_boundary.AirframeParams) are declared as
  uav/* properties in <aerodynamics> below; the aerodynamic functions use the same properties,
  so there is one source for each number.
-->
<fdm_config name="paper_uav" version="2.0" release="ALPHA"
  xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
  xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author> uavrelay </author>
    <filecreationdate> 2026-12-13 </filecreationdate>
    <version> 1 </version>
    <description> 10 kg electric fixed-wing with the paper's drag polar (c1 = 9.26e-4, c2 = 2250) </description>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 1.8 </wingarea>
    <wingspan unit="M"> 1.7 </wingspan>
    <chord unit="M"> 1.0588 </chord>
    <htailarea unit="M2"> 0.25 </htailarea>
    <htailarm unit="M"> 0.9 </htailarm>
    <vtailarea unit="M2"> 0.12 </vtailarea>
    <vtailarm unit="M"> 0.9 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.5 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.2 </x> <y> 0 </y> <z> 0.05 </z> </location>
    <location name="VRP" unit="M"> <x> 0.5 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 1.2 </ixx>
    <iyy unit="KG*M2"> 2.0 </iyy>
    <izz unit="KG*M2"> 3.0 </izz>
    <ixz unit="KG*M2"> 0.0 </ixz>
    <emptywt unit="KG"> 10.0 </emptywt>
    <location name="CG" unit="M"> <x> 0.5 </x> <y> 0 </y> <z> 0 </z> </location>
  </mass_balance>

  <ground_reactions>
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> 0.0 </x> <y> 0 </y> <z> 0 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 500 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 50 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 1.5 </x> <y> 0 </y> <z> 0.1 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 500 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 50 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_WING_TIP">
      <location unit="M"> <x> 0.5 </x> <y> -0.85 </y> <z> 0 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 500 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 50 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_WING_TIP">
      <location unit="M"> <x> 0.5 </x> <y> 0.85 </y> <z> 0 </z> </location>
      <static_friction> 0.8 </static_friction> <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="LBS/FT"> 500 </spring_coeff> <damping_coeff unit="LBS/FT/SEC"> 50 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="paper_uav_motor">
      <thruster file="paper_uav_prop">
        <location unit="M"> <x> 0.0 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <roll> 0 </roll> <pitch> 0 </pitch> <yaw> 0 </yaw> </orient>
        <sense> 1 </sense>
        <p_factor> 0.0 </p_factor>
      </thruster>
    </engine>
  </propulsion>

  <system file="uav_autopilot"/>
  <system file="uav_actuators"/>
  <system file="uav_energy_meter"/>

  <aerodynamics>
    <!-- Airframe parameters (SI or dimensionless), shared with the Python guidance. -->
    <property value="8.890e-4"> uav/cd0 </property>              <!-- zero-lift drag coefficient -->
    <property value="0.24353"> uav/k-induced </property>         <!-- induced drag factor K -->
    <property value="0.25"> uav/cl0 </property>                  <!-- lift coefficient at alpha = 0 -->
    <property value="3.5"> uav/cl-alpha-per-rad </property>      <!-- lift slope [1/rad] -->
    <property value="1.405"> uav/cl-max </property>               <!-- CLmax -->
    <property value="0.33"> uav/alpha-stall-rad </property>       <!-- alpha at CLmax [rad] -->
    <property value="0.25"> uav/cd-brake-max </property>          <!-- speed brake drag increment at full deflection -->
    <property value="0.25"> uav/elevator-max-rad </property>
    <property value="0.35"> uav/aileron-max-rad </property>
    <property value="0.35"> uav/rudder-max-rad </property>
    <property value="300.0"> uav/motor-kv-rpm-per-volt </property> <!-- = Engines/paper_uav_motor.xml -->
    <property value="0.08"> uav/motor-resistance-ohm </property>
    <property value="1.0"> uav/motor-noload-current-A </property>
    <property value="25.2"> uav/motor-max-volts </property>

    <function name="aero/coefficient/CL_alpha">
      <description> Lift coefficient against angle of attack: linear CL0 + CLalpha alpha to CLmax, then a stall break </description>
      <table>
        <independentVar lookup="row"> aero/alpha-rad </independentVar>
        <tableData>
          -1.57   0.0
          -0.50  -0.45
          -0.20  -0.45
           0.00   0.25
           0.33   1.405
           0.40   1.15
           0.60   0.95
           1.00   0.80
           1.57   0.0
        </tableData>
      </table>
    </function>

    <axis name="DRAG">
      <function name="aero/force/D_polar">
        <description> Drag polar qbar S (CD0 + K CL^2) </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <sum>
            <property> uav/cd0 </property>
            <product>
              <property> uav/k-induced </property>
              <property> aero/coefficient/CL_alpha </property>
              <property> aero/coefficient/CL_alpha </property>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/force/D_stall">
        <description> Separated-flow drag beyond the stall angle </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <table>
            <independentVar lookup="row"> aero/alpha-rad </independentVar>
            <tableData>
              -1.57   1.2
              -0.50   0.3
              -0.25   0.0
               0.33   0.0
               0.50   0.3
               1.57   1.2
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/D_brake">
        <description> Speed brake: qbar S CD_brake_max brake_pos </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> uav/cd-brake-max </property>
          <property> fcs/speedbrake-pos-norm </property>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/Y_beta">
        <description> Side force from sideslip (CYbeta = -0.4) and rudder (CYdr = 0.1) </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <sum>
            <product> <value> -0.4 </value> <property> aero/beta-rad </property> </product>
            <product> <value> 0.1 </value> <property> fcs/rudder-pos-rad </property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="LIFT">
      <function name="aero/force/L_alpha">
        <description> Lift qbar S CL(alpha) </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> aero/coefficient/CL_alpha </property>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/l_total">
        <description> Roll: Clbeta = -0.06, Clp = -0.4, Clr = 0.1, Clda = 0.25 per rad </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <sum>
            <product> <value> -0.06 </value> <property> aero/beta-rad </property> </product>
            <product> <value> -0.4 </value> <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> 0.1 </value> <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> 0.25 </value> <property> fcs/left-aileron-pos-rad </property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/m_total">
        <description> Pitch: Cm0 = 0.05, Cmalpha = -0.5, Cmq = -5, Cmde = -0.8 per rad (positive elevator is nose down) </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <sum>
            <value> 0.05 </value>
            <product> <value> -0.5 </value> <property> aero/alpha-rad </property> </product>
            <product> <value> -5.0 </value> <property> aero/ci2vel </property> <property> velocities/q-aero-rad_sec </property> </product>
            <product> <value> -0.8 </value> <property> fcs/elevator-pos-rad </property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/n_total">
        <description> Yaw: Cnbeta = 0.08, Cnr = -0.15, Cnp = -0.05, Cnda = -0.01, Cndr = 0.06 per rad (positive rudder is nose right) </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <sum>
            <product> <value> 0.08 </value> <property> aero/beta-rad </property> </product>
            <product> <value> -0.15 </value> <property> aero/bi2vel </property> <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> -0.05 </value> <property> aero/bi2vel </property> <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> -0.01 </value> <property> fcs/left-aileron-pos-rad </property> </product>
            <product> <value> 0.06 </value> <property> fcs/rudder-pos-rad </property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
