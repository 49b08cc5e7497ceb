<?xml version="1.0"?>
<!--
  Aerosonde small UAV for JSBSim, built from published data.

  Primary source (cited as [BM]): R. W. Beard and T. W. McLain, "Small Unmanned Aircraft:
  Theory and Practice", Princeton University Press, 2012, Appendix E ("Airframe parameters",
  Table E.2, Aerosonde UAV) and chapter 4 (the force and moment model; the lift blending
  and drag formulas are its eqs. 4.9-4.11).
  Propeller and motor: the McLain addendum "Propeller thrust and torque" to chapter 4
  (cited as [BM-prop]; see Engines/aerosonde_prop.xml and Engines/aerosonde_motor.xml).

  Frames and conventions
  - Structural frame in metres: x aft from the nose, y right, z up (JSBSim convention).
  - [BM] give every moment coefficient about the centre of gravity, so the aerodynamic
    reference point (AERORP) is placed at the CG and the thrust line passes through it.
  - Control deflections in radians: positive elevator gives a nose-down moment
    (C_m_delta_e < 0), positive aileron a right-wing-down moment (C_l_delta_a > 0), positive
    rudder (fcs/rudder-pos-rad) a nose-right moment (deviation 5), as the shared autopilot
    aircraft/systems/uav_autopilot.xml expects.
  - The longitudinal Table E.2 set is used as published, including its sign quirk
    C_L_delta_e = -0.36 together with C_m_delta_e = -0.5 (an aft tail deflected to pitch the
    nose down should add lift); the book's later revision changed it (C_L_delta_e = 0.13,
    C_m_delta_e = -0.99). The effect is small: 0.05 of C_L at cruise.

  Deviations from [BM], each deliberate
  1. Drag: [BM] eq. 4.11 (the "nonlinear" model) is C_D = C_D_p + (C_L_0 + C_L_alpha alpha)^2
     / (pi e AR). Here the quadratic term uses the total lift coefficient (including the
     elevator and pitch-rate parts), so the airframe has exactly the drag polar
     C_D = C_D_p + K C_L^2, K = 1 / (pi e AR), that the energy model's c1 = rho S C_D_p / 2 and
     c2 = 2 K W^2 / (rho S) assume. Below stall the two differ by the elevator's lift share only.
  2. A speed brake (not on the real Aerosonde): an actuated drag increment
     Delta C_D = 0.30 at full deployment (uav/cd-brake-max), sized so the airframe can shed
     about 2.8 m/s^2 at 20 m/s (m a = q S Delta C_D); its force is aero/force/D_brake. It is a design choice of this project, not published data.
  3. Contact points (nose, tail, wing tips) so that ground contact is detected as a crash.
  4. Lateral control derivatives: the 2012 Table E.2 values (C_l_delta_a = 0.08,
     C_n_delta_a = 0.06, C_l_delta_r = 0.105, C_n_delta_r = -0.032, C_Y_delta_r = -0.17) couple
     roll and yaw so strongly (the rudder rolls the aircraft more than the ailerons do) that
     JSBSim's axis-by-axis trim diverges (measured: ailerons and rudder saturate even in straight
     flight). The book's revised Aerosonde set (uavbook.byu.edu aerosonde_parameters.py, 2019+)
     is used for these six control derivatives only: C_Y_delta_a = 0.075, C_l_delta_a = 0.17,
     C_n_delta_a = -0.011, C_Y_delta_r = 0.19, C_l_delta_r = 0.0024, C_n_delta_r = -0.069.
     All stability derivatives and the whole longitudinal set stay those of Table E.2.
  5. Rudder sign: the shared autopilot (aircraft/systems/uav_autopilot.xml) uses "positive
     rudder yaws right"; [BM]'s positive delta_r yaws left (C_n_delta_r < 0), so the aero
     functions use delta_r = -fcs/rudder-pos-rad. Elevator (positive nose down) and aileron
     (positive rolls right, fcs/left-aileron-pos-rad) follow [BM] directly.
  6. Propeller inertia 3.5e-2 kg m^2 instead of a realistic 2.2e-3 so that JSBSim's trim
     converges with this stiff motor (see Engines/aerosonde_prop.xml); the excess gyroscopic
     moment is removed by the *_prop_gyro_compensation terms below, and the excess reaction
     torque of spinning the propeller up or down by aero/moment/l_prop_inertia_compensation.

  Structural and operating limits (documented here; the flight harness checks them)
  - Load factor: +3.8 g / -1.5 g (FAR 23 "normal category" limits, adopted as a conservative
    assumption: the Aerosonde's own structural limits are not published in [BM]).
  - Never-exceed airspeed 40 m/s (assumption: above the Aerosonde's published cruise range of
    about 18 to 32 m/s, Holland et al., Bull. Amer. Meteor. Soc. 82(5), 2001).
  - Stall: the [BM] lift model (eq. 4.9, M = 50, alpha_0 = 0.4712 rad) peaks at
    C_L,max = 1.632 at alpha = 0.412 rad (alpha part only); at W = 132.4 N, S = 0.55 m^2 and
    rho = 1.158 kg/m^3 (588 m MSL) that is a stall speed of about 16 m/s.
  These values are also exposed as uav/* properties (top of <aerodynamics>).
-->
<fdm_config name="aerosonde" version="2.0" release="BETA"
            xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
            xsi:noNamespaceSchemaLocation="http://jsbsim.sourceforge.net/JSBSim.xsd">

  <fileheader>
    <author> uavrelay project </author>
    <filecreationdate> 2026-12-13 </filecreationdate>
    <version> 1 </version>
    <description> Aerosonde small UAV from Beard and McLain (2012), Appendix E </description>
    <reference refID="BM" author="R. W. Beard and T. W. McLain"
               title="Small Unmanned Aircraft: Theory and Practice" date="2012"/>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.55 </wingarea>        <!-- S [BM] Table E.2 -->
    <wingspan unit="M"> 2.8956 </wingspan>       <!-- b [BM] Table E.2 -->
    <chord unit="M"> 0.18994 </chord>            <!-- c [BM] Table E.2 -->
    <location name="AERORP" unit="M">            <!-- at the CG: [BM] moments are about the CG -->
      <x> 0.60 </x> <y> 0.0 </y> <z> 0.0 </z>
    </location>
    <location name="EYEPOINT" unit="M">
      <x> 0.10 </x> <y> 0.0 </y> <z> 0.0 </z>
    </location>
    <location name="VRP" unit="M">
      <x> 0.60 </x> <y> 0.0 </y> <z> 0.0 </z>
    </location>
  </metrics>

  <mass_balance>
    <!-- [BM] Table E.2. [BM]'s J_xz = 0.1204 kg m^2 is the product int(x z) dm, and their
         tensor holds -J_xz off the diagonal. JSBSim's default (negated_crossproduct_inertia =
         "true") expects the negated product, ixz = -int(x z) dm, and places it in the tensor as
         given; jsbsim's own f16.xml writes Stevens and Lewis' J_xz = +982 slug ft^2 as -982 the
         same way. Hence ixz = -0.1204. -->
    <ixx unit="KG*M2"> 0.8244 </ixx>
    <iyy unit="KG*M2"> 1.135 </iyy>
    <izz unit="KG*M2"> 1.759 </izz>
    <ixz unit="KG*M2"> -0.1204 </ixz>
    <emptywt unit="KG"> 13.5 </emptywt>          <!-- m [BM] Table E.2 -->
    <location name="CG" unit="M">
      <x> 0.60 </x> <y> 0.0 </y> <z> 0.0 </z>
    </location>
  </mass_balance>

  <ground_reactions>
    <!-- Structure contacts only: the Aerosonde is catapult launched and has no gear. Any
         contact in flight is a crash; the spring keeps JSBSim's state finite (no NaN). -->
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> 0.00 </x> <y> 0.0 </y> <z> -0.10 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 400.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 1.70 </x> <y> 0.0 </y> <z> -0.05 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 400.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_WINGTIP">
      <location unit="M"> <x> 0.60 </x> <y> -1.4478 </y> <z> 0.05 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 400.0 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_WINGTIP">
      <location unit="M"> <x> 0.60 </x> <y> 1.4478 </y> <z> 0.05 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 4000.0 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 400.0 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <!-- Pusher behind the wing, as the real Aerosonde; thrust line through the CG ([BM]
         chapter 4 puts the propeller force on the body x axis). -->
    <engine file="aerosonde_motor">
      <thruster file="aerosonde_prop">
        <location unit="M"> <x> 1.05 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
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
    <!-- Airframe constants read by the Python guidance (flight_sim.jsbsim_boundary.AirframeParams)
         and by the shared systems; the functions below use the same numbers. -->
    <property value="0.0437"> uav/cd0 </property>               <!-- C_D_p [BM] Table E.2 -->
    <property value="0.023200"> uav/k-induced </property>       <!-- 1/(pi e AR), e = 0.9, AR = 15.2448 -->
    <property value="0.28"> uav/cl0 </property>                 <!-- C_L_0 [BM] Table E.2 -->
    <property value="3.45"> uav/cl-alpha-per-rad </property>    <!-- C_L_alpha [BM] Table E.2 -->
    <property value="1.632"> uav/cl-max </property>             <!-- peak of [BM] eq. 4.9 (alpha part) -->
    <property value="0.412"> uav/alpha-stall-rad </property>    <!-- alpha at that peak -->
    <property value="0.30"> uav/cd-brake-max </property>        <!-- speed brake, deviation 2 -->
    <property value="0.5236"> uav/elevator-max-rad </property>  <!-- +-30 deg (assumption; [BM] ch. 6 use up to 45 deg) -->
    <property value="0.5236"> uav/aileron-max-rad </property>
    <property value="0.5236"> uav/rudder-max-rad </property>
    <property value="145.0"> uav/motor-kv-rpm-per-volt </property>  <!-- = Engines/aerosonde_motor.xml -->
    <property value="0.042"> uav/motor-resistance-ohm </property>
    <property value="1.5"> uav/motor-noload-current-A </property>
    <property value="44.4"> uav/motor-max-volts </property>
    <!-- Structural and operating limits (see the header). -->
    <property value="3.8"> uav/load-factor-max </property>
    <property value="-1.5"> uav/load-factor-min </property>
    <property value="40.0"> uav/airspeed-never-exceed-mps </property>
    <!-- Propeller gyroscopic compensation (deviation 6): fraction of the modelled propeller's
         gyroscopic moment removed, 1 - I_real / I_model = 1 - 2.2e-3 / 3.5e-2. -->
    <property value="0.937"> uav/prop-gyro-removed-fraction </property>

    <!-- Pre-functions (evaluated in file order, before the axes). Coefficients: [BM] Table E.2.
         Rates are non-dimensionalised as in [BM] chapter 4: c/(2 V_a) q and b/(2 V_a) p, r
         (JSBSim's aero/ci2vel and aero/bi2vel). -->
    <function name="aero/function/sigma">
      <description>
        [BM] eq. 4.10, the blending function between the linear lift model and a flat plate:
        sigma = (1 + e^(-M (alpha - alpha_0)) + e^(M (alpha + alpha_0)))
                / ((1 + e^(-M (alpha - alpha_0))) (1 + e^(M (alpha + alpha_0)))),
        M = 50, alpha_0 = 0.4712 rad.
      </description>
      <quotient>
        <sum>
          <value> 1.0 </value>
          <exp> <product> <value> -50.0 </value>
            <difference> <property> aero/alpha-rad </property> <value> 0.4712 </value> </difference>
          </product> </exp>
          <exp> <product> <value> 50.0 </value>
            <sum> <property> aero/alpha-rad </property> <value> 0.4712 </value> </sum>
          </product> </exp>
        </sum>
        <product>
          <sum>
            <value> 1.0 </value>
            <exp> <product> <value> -50.0 </value>
              <difference> <property> aero/alpha-rad </property> <value> 0.4712 </value> </difference>
            </product> </exp>
          </sum>
          <sum>
            <value> 1.0 </value>
            <exp> <product> <value> 50.0 </value>
              <sum> <property> aero/alpha-rad </property> <value> 0.4712 </value> </sum>
            </product> </exp>
          </sum>
        </product>
      </quotient>
    </function>

    <function name="aero/function/CL-alpha">
      <description>
        [BM] eq. 4.9: C_L(alpha) = (1 - sigma) (C_L_0 + C_L_alpha alpha)
                                   + sigma 2 sign(alpha) sin^2(alpha) cos(alpha),
        C_L_0 = 0.28, C_L_alpha = 3.45 /rad.
      </description>
      <sum>
        <product>
          <difference> <value> 1.0 </value> <property> aero/function/sigma </property> </difference>
          <sum>
            <value> 0.28 </value>
            <product> <value> 3.45 </value> <property> aero/alpha-rad </property> </product>
          </sum>
        </product>
        <product>
          <property> aero/function/sigma </property>
          <value> 2.0 </value>
          <sign> <property> aero/alpha-rad </property> </sign>
          <pow> <sin> <property> aero/alpha-rad </property> </sin> <value> 2 </value> </pow>
          <cos> <property> aero/alpha-rad </property> </cos>
        </product>
      </sum>
    </function>

    <function name="aero/function/CL-total">
      <description>
        Total lift coefficient, [BM] chapter 4 lift with eq. 4.9:
        C_L = C_L(alpha) + C_L_q c/(2 V_a) q + C_L_delta_e delta_e,
        C_L_q = 0, C_L_delta_e = -0.36 /rad ([BM] Table E.2, sign as published).
      </description>
      <sum>
        <property> aero/function/CL-alpha </property>
        <product> <value> 0.0 </value> <property> aero/ci2vel </property>
                  <property> velocities/q-aero-rad_sec </property> </product>
        <product> <value> -0.36 </value> <property> fcs/elevator-pos-rad </property> </product>
      </sum>
    </function>

    <axis name="DRAG">
      <function name="aero/force/D_polar">
        <description>
          Drag polar C_D = C_D_p + K C_L^2, K = 1/(pi e AR), AR = b^2/S = 15.2448,
          e = 0.9, C_D_p = 0.0437 ([BM] Table E.2, eq. 4.11; C_L is the total lift
          coefficient, deviation 1 in the header): K = 1/(pi 0.9 15.2448) = 0.023200.
          C_D_q = 0, C_D_delta_e = 0 ([BM] Table E.2).
        </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <sum>
            <property> uav/cd0 </property>
            <product>
              <property> uav/k-induced </property>
              <pow> <property> aero/function/CL-total </property> <value> 2 </value> </pow>
            </product>
          </sum>
        </product>
      </function>
      <function name="aero/force/D_brake">
        <description> Speed brake: Delta C_D = 0.30 x deployment (deviation 2 in the header). </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> fcs/speedbrake-pos-norm </property>
          <property> uav/cd-brake-max </property>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/Y">
        <description>
          [BM] chapter 4 lateral model: C_Y = C_Y_0 + C_Y_beta beta + C_Y_p b/(2V) p + C_Y_r b/(2V) r
          + C_Y_delta_a delta_a + C_Y_delta_r delta_r, with C_Y_0 = 0, C_Y_beta = -0.98,
          C_Y_p = 0, C_Y_r = 0 ([BM] Table E.2) and the revised control derivatives
          C_Y_delta_a = 0.075, C_Y_delta_r = 0.19 (deviation 4 in the header).
          delta_r = -fcs/rudder-pos-rad (deviation 5: positive rudder-pos-rad is nose right).
        </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <sum>
            <product> <value> -0.98 </value> <property> aero/beta-rad </property> </product>
            <product> <value> 0.075 </value> <property> fcs/left-aileron-pos-rad </property> </product>
            <product> <value> -0.19 </value> <property> fcs/rudder-pos-rad </property> </product>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="LIFT">
      <function name="aero/force/L">
        <description> Lift = qbar S C_L, C_L = aero/function/CL-total. </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> aero/function/CL-total </property>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/l">
        <description>
          [BM] chapter 4 lateral model: C_l = C_l_0 + C_l_beta beta + C_l_p b/(2V) p + C_l_r b/(2V) r
          + C_l_delta_a delta_a + C_l_delta_r delta_r, with C_l_0 = 0, C_l_beta = -0.12,
          C_l_p = -0.26, C_l_r = 0.14 ([BM] Table E.2) and the revised control derivatives
          C_l_delta_a = 0.17, C_l_delta_r = 0.0024 (deviation 4). delta_a = fcs/left-aileron-pos-rad.
        </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <sum>
            <product> <value> -0.12 </value> <property> aero/beta-rad </property> </product>
            <product> <value> -0.26 </value> <property> aero/bi2vel </property>
                      <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> 0.14 </value> <property> aero/bi2vel </property>
                      <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> 0.17 </value> <property> fcs/left-aileron-pos-rad </property> </product>
            <product> <value> -0.0024 </value> <property> fcs/rudder-pos-rad </property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/l_prop_inertia_compensation">
        <description> Removes uav/prop-gyro-removed-fraction of the part of the propeller's rolling
          moment that spins the propeller up or down, deviation 6. The motor's reaction torque
          moments/l-prop-lbsft is the aerodynamic torque (-propeller-power / omega, what the air
          takes) plus I_model domega/dt; with the 16 times too large I_model a throttle step moves
          16 times the real angular momentum into the airframe (measured: 44 N m for a step from
          trim to closed throttle at 20 m/s, and roll upsets past 100 deg once the autopilot closes
          the throttle before braking), so this removes the fraction 1 - I_real / I_model of that
          part; it is zero in steady flight (identification and trims are unchanged). </description>
        <product>
          <value> -1.0 </value>
          <property> uav/prop-gyro-removed-fraction </property>
          <sum>
            <property> moments/l-prop-lbsft </property>
            <quotient>
              <property> propulsion/engine[0]/propeller-power-ftlbps </property>
              <max>
                <product> <property> propulsion/engine[0]/propeller-rpm </property> <value> 0.10471976 </value> </product>
                <value> 1.0 </value>
              </max>
            </quotient>
          </sum>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/m">
        <description>
          [BM] chapter 4 pitching moment with Table E.2: C_m = C_m_0 + C_m_alpha alpha + C_m_q c/(2V) q
          + C_m_delta_e delta_e, with C_m_0 = -0.02338, C_m_alpha = -0.38 /rad,
          C_m_q = -3.6, C_m_delta_e = -0.5 /rad.
        </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> metrics/cbarw-ft </property>
          <sum>
            <value> -0.02338 </value>
            <product> <value> -0.38 </value> <property> aero/alpha-rad </property> </product>
            <product> <value> -3.6 </value> <property> aero/ci2vel </property>
                      <property> velocities/q-aero-rad_sec </property> </product>
            <product> <value> -0.5 </value> <property> fcs/elevator-pos-rad </property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/m_prop_gyro_compensation">
        <description> Removes uav/prop-gyro-removed-fraction of the propeller's pitching moment
          (purely gyroscopic: the thrust line passes through the CG), deviation 6. </description>
        <product>
          <value> -1.0 </value>
          <property> uav/prop-gyro-removed-fraction </property>
          <property> moments/m-prop-lbsft </property>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/n">
        <description>
          [BM] chapter 4 lateral model: C_n = C_n_0 + C_n_beta beta + C_n_p b/(2V) p + C_n_r b/(2V) r
          + C_n_delta_a delta_a + C_n_delta_r delta_r, with C_n_0 = 0, C_n_beta = 0.25,
          C_n_p = 0.022, C_n_r = -0.35 ([BM] Table E.2) and the revised control derivatives
          C_n_delta_a = -0.011, C_n_delta_r = -0.069 (deviation 4; delta_r = -rudder-pos-rad).
        </description>
        <product>
          <property> aero/qbar-psf </property>
          <property> metrics/Sw-sqft </property>
          <property> metrics/bw-ft </property>
          <sum>
            <product> <value> 0.25 </value> <property> aero/beta-rad </property> </product>
            <product> <value> 0.022 </value> <property> aero/bi2vel </property>
                      <property> velocities/p-aero-rad_sec </property> </product>
            <product> <value> -0.35 </value> <property> aero/bi2vel </property>
                      <property> velocities/r-aero-rad_sec </property> </product>
            <product> <value> -0.011 </value> <property> fcs/left-aileron-pos-rad </property> </product>
            <product> <value> 0.069 </value> <property> fcs/rudder-pos-rad </property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/n_prop_gyro_compensation">
        <description> Removes uav/prop-gyro-removed-fraction of the propeller's yawing moment
          (purely gyroscopic, p_factor = 0), deviation 6. </description>
        <product>
          <value> -1.0 </value>
          <property> uav/prop-gyro-removed-fraction </property>
          <property> moments/n-prop-lbsft </property>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
