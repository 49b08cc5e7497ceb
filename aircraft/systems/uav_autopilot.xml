<?xml version="1.0"?>
<!--
  uav_autopilot: the inner loops of the uavrelay fixed-wings (shared by every airframe).
  Outer guidance (where to fly, how fast, which bank) runs in Python at 20-50 Hz
  (flight_sim/guidance.py); these loops run every second simulation step (execrate 2: 60 Hz at
  JSBSim's 120 Hz, an order of magnitude above the roll and pitch bandwidths; 13 % faster
  stepping than at every step) in JSBSim's units (ft, ft/s, lbf, rad): no unit conversion
  happens in this file.

  Contract
    inputs set by the guidance:
      ap/engaged              0: trim / manual, 1: these loops drive the actuators (uav_actuators.xml)
      ap/vt-cmd-fps           airspeed command
      ap/thrust-ff-lbs        feed-forward thrust: the drag model plus mass times the planned
                              along-track acceleration; negative asks for braking
      ap/h-cmd-ft             altitude command (above mean sea level)
      ap/hdot-ff-fps          feed-forward climb rate
      ap/alpha-ff-rad         angle of attack the lift model needs at this speed and bank
      ap/roll-cmd-rad         bank command (the guidance already limits it for stall margin)
      ap/vt-floor-fps         lowest airspeed the guidance allows (stall speed plus margin): any
                              deceleration (idle propeller, speed brake) fades out as the
                              airspeed approaches it
    airframe constant read: uav/cd-brake-max (aircraft file), metrics/Sw-sqft, inertia/mass-slugs;
    state read: propulsion/engine[0]/thrust-lbs, fcs/speedbrake-pos-norm (uav_actuators.xml)
    overridable gains (ap/gain/*, defaults below), all of them with their units
    outputs: ap/throttle-out-norm [0, 1] (0 while the speed brake is open), ap/brake-out-norm
             [0, 1] (0 while the throttle is above idle), ap/elevator-out-norm,
             ap/aileron-out-norm, ap/rudder-out-norm [-1, 1] (positive elevator is nose down,
             positive aileron rolls right, positive rudder yaws right)

  Channels
    airspeed:  one signed command thrust_cmd = thrust_ff + m (kv e_v + ki_v integral(e_v)),
               its negative part faded out over the 5 ft/s above the airspeed floor
               (thrust_alloc), allocated so that the propeller never thrusts against the open
               brake (MODEL.md "Planning without free braking", effect 2): the throttle tracks
               thrust_alloc (PI on measured thrust T, from the trimmed throttle), down to its
               idle thrust (negative when the propeller windmills); only once the throttle is at
               idle does the brake take what is left, brake = max(T - thrust_alloc, 0) /
               (qbar S CD_brake_max); and while the brake is open the throttle stays at idle with
               its integrator held, until the brake has closed.
    altitude:  gamma_cmd = (hdot_ff + kh e_h + ki_h integral(e_h) - k_prot max(V_floor - V, 0)) / V
               (below the airspeed floor the aircraft trades height for speed), pitch_cmd =
               gamma_cmd + alpha_ff cos(phi); elevator = kth (theta - pitch_cmd) + ki_th
               integral + kq (q - q_turn), q_turn = g tan(phi) sin(phi) / V; then the alpha
               limiter, which has priority over the pitch loop: elevator >= k_alpha (alpha +
               tau alphadot - (alpha_stall - margin)) (never more nose-up than that; positive is
               nose down), with the pitch and altitude integrators held while it acts. An
               additive limiter lost against a saturated pitch loop in a steep turn (the
               aerosonde's accelerated stall at 21.5 m/s, alpha 42 deg); ap/gain/alpha-limit-per-rad
               = 0 switches it off (flight_sim.fly's stall_protection=False: a plain autopilot).
               The floor binds once it reaches the elevator that holds the angle of attack, which
               at high alpha is far nose-up already, so it caps alpha about (that elevator) /
               k_alpha below the threshold: with k_alpha = 8 paper_uav was held at alpha 9.6 deg
               (threshold 15.5 deg) at 11 m/s in a 30 deg bank (a flight-aware plan at 1.3 V_s in
               5 m/s of wind), could not hold its height and sank 16 m; with 16 it flies that
               plan at up to alpha 11.7 deg and at most 2.7 m below its height, and the
               aerosonde's too-tight turn (tests/test_aerosonde.py) still peaks at 19.9 deg
               (its stall angle: 23.6 deg).
    bank:      aileron = kphi e_phi + ki_phi integral(e_phi) - kp p; rudder = kbeta beta - kr (r - r_turn).
  Anti-windup: every integrator holds (pid trigger > 0) while its output is saturated in the
  direction its input pushes; the throttle's also while the brake is open. Until ap/engaged is 1
  the thrust command is the measured thrust, so engaging starts from the trimmed throttle with the
  brake closed (bumpless).
-->
<system name="uav_autopilot">
  <property value="0"> ap/vt-cmd-fps </property>
  <property value="0"> ap/thrust-ff-lbs </property>
  <property value="0"> ap/h-cmd-ft </property>
  <property value="0"> ap/hdot-ff-fps </property>
  <property value="0"> ap/alpha-ff-rad </property>
  <property value="0"> ap/roll-cmd-rad </property>
  <property value="0"> ap/vt-floor-fps </property>

  <property value="1.0"> ap/gain/speed-kp-per-s </property>        <!-- accel per airspeed error [1/s] -->
  <property value="0.2"> ap/gain/speed-ki-per-s2 </property>
  <property value="0.03"> ap/gain/thrust-kp-per-lbf </property>   <!-- throttle per thrust error -->
  <property value="0.6"> ap/gain/thrust-ki-per-lbf-s </property>
  <property value="0.6"> ap/gain/alt-kh-per-s </property>          <!-- climb rate per altitude error [1/s] -->
  <property value="0.05"> ap/gain/alt-ki-per-s2 </property>
  <property value="0.25"> ap/gain/gamma-max-rad </property>
  <property value="3.0"> ap/gain/speed-protect-per-s </property>   <!-- sink rate per airspeed deficit below the floor [1/s] -->
  <property value="2.0"> ap/gain/pitch-kp-per-rad </property>      <!-- elevator per pitch error -->
  <property value="1.0"> ap/gain/pitch-ki-per-rad-s </property>
  <property value="0.3"> ap/gain/pitch-kq-s </property>            <!-- elevator per pitch rate [s] -->
  <property value="0.06"> ap/gain/alpha-margin-rad </property>     <!-- alpha limiter threshold below the stall angle [rad] -->
  <property value="16.0"> ap/gain/alpha-limit-per-rad </property>  <!-- elevator floor per rad of predicted alpha (0: limiter off) -->
  <property value="0.15"> ap/gain/alpha-lead-s </property>          <!-- predicted alpha = alpha + this times alpha rate [s] -->
  <property value="1.5"> ap/gain/roll-kp-per-rad </property>
  <property value="0.3"> ap/gain/roll-ki-per-rad-s </property>
  <property value="0.15"> ap/gain/roll-kp-s </property>            <!-- aileron per roll rate [s] -->
  <property value="1.5"> ap/gain/yaw-kbeta-per-rad </property>
  <property value="0.3"> ap/gain/yaw-kr-s </property>

  <channel name="airspeed" execrate="2">
    <fcs_function name="ap/vt-error-fps">
      <function> <difference> <property> ap/vt-cmd-fps </property> <property> velocities/vt-fps </property> </difference> </function>
    </fcs_function>
    <fcs_function name="ap/speed-windup">
      <description> 1 while the throttle is full and the aircraft is slow, or the brake full and it is fast </description>
      <function>
        <or>
          <and> <ge> <property> ap/throttle-out-norm </property> <value> 0.999 </value> </ge> <gt> <property> ap/vt-error-fps </property> <value> 0 </value> </gt> </and>
          <and> <ge> <property> ap/brake-out-norm </property> <value> 0.999 </value> </ge> <lt> <property> ap/vt-error-fps </property> <value> 0 </value> </lt> </and>
          <eq> <property> ap/engaged </property> <value> 0 </value> </eq>
        </or>
      </function>
    </fcs_function>
    <pid name="ap/speed-integral-fps">
      <input> ap/vt-error-fps </input>
      <kp> 0 </kp> <ki> ap/gain/speed-ki-per-s2 </ki> <kd> 0 </kd>
      <trigger> ap/speed-windup </trigger>
      <clipto> <min> -3 </min> <max> 3 </max> </clipto>
    </pid>
    <fcs_function name="ap/thrust-cmd-lbs">
      <description> The signed thrust command; until the loops are engaged, the measured thrust,
        so that the first step after engaging starts from the trimmed throttle with the brake
        closed (the outputs of a step are computed before the guidance's first command reaches them) </description>
      <function>
        <ifthen>
          <eq> <property> ap/engaged </property> <value> 0 </value> </eq>
          <property> propulsion/engine[0]/thrust-lbs </property>
          <sum>
            <property> ap/thrust-ff-lbs </property>
            <product>
              <property> inertia/mass-slugs </property>
              <sum>
                <product> <property> ap/gain/speed-kp-per-s </property> <property> ap/vt-error-fps </property> </product>
                <property> ap/speed-integral-fps </property>
              </sum>
            </product>
          </sum>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="ap/decel-fade-norm">
      <description> 1 above the airspeed floor ap/vt-floor-fps plus 5 ft/s, fading to 0 at the
        floor: deceleration (a negative thrust command) never takes the aircraft below it </description>
      <function>
        <quotient>
          <difference> <property> velocities/vt-fps </property> <property> ap/vt-floor-fps </property> </difference>
          <value> 5 </value>
        </quotient>
      </function>
      <clipto> <min> 0 </min> <max> 1 </max> </clipto>
    </fcs_function>
    <fcs_function name="ap/thrust-alloc-lbs">
      <description> The thrust the propeller and brake are to give together: thrust_cmd, its
        negative part faded out towards the airspeed floor (ap/decel-fade-norm) </description>
      <function>
        <ifthen>
          <lt> <property> ap/thrust-cmd-lbs </property> <value> 0 </value> </lt>
          <product> <property> ap/thrust-cmd-lbs </property> <property> ap/decel-fade-norm </property> </product>
          <property> ap/thrust-cmd-lbs </property>
        </ifthen>
      </function>
    </fcs_function>
    <fcs_function name="ap/thrust-error-lbs">
      <description> The allocated thrust against the measured thrust: a command below the idle
        propeller's thrust drives the throttle to idle (and the brake takes the rest) </description>
      <function>
        <difference>
          <property> ap/thrust-alloc-lbs </property>
          <property> propulsion/engine[0]/thrust-lbs </property>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="ap/brake-open">
      <description> 1 while the speed brake is not closed (its position, one step old): the throttle must stay at idle </description>
      <function>
        <gt> <property> fcs/speedbrake-pos-norm </property> <value> 0.002 </value> </gt>
      </function>
    </fcs_function>
    <fcs_function name="ap/throttle-windup">
      <function>
        <or>
          <and> <ge> <property> ap/throttle-out-norm </property> <value> 0.999 </value> </ge> <gt> <property> ap/thrust-error-lbs </property> <value> 0 </value> </gt> </and>
          <and> <le> <property> ap/throttle-out-norm </property> <value> 0.001 </value> </le> <lt> <property> ap/thrust-error-lbs </property> <value> 0 </value> </lt> </and>
          <eq> <property> ap/brake-open </property> <value> 1 </value> </eq>
          <eq> <property> ap/engaged </property> <value> 0 </value> </eq>
        </or>
      </function>
    </fcs_function>
    <pid name="ap/throttle-integral-norm">
      <input> ap/thrust-error-lbs </input>
      <kp> 0 </kp> <ki> ap/gain/thrust-ki-per-lbf-s </ki> <kd> 0 </kd>
      <trigger> ap/throttle-windup </trigger>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </pid>
    <fcs_function name="ap/throttle-out-norm">
      <description> PI on thrust from the trimmed throttle; idle while the brake is open </description>
      <function>
        <ifthen>
          <eq> <property> ap/brake-open </property> <value> 1 </value> </eq>
          <value> 0 </value>
          <sum>
            <property> fcs/throttle-cmd-norm[0] </property>
            <property> ap/throttle-integral-norm </property>
            <product> <property> ap/gain/thrust-kp-per-lbf </property> <property> ap/thrust-error-lbs </property> </product>
          </sum>
        </ifthen>
      </function>
      <clipto> <min> 0 </min> <max> 1 </max> </clipto>
    </fcs_function>
    <fcs_function name="ap/brake-out-norm">
      <description> brake = max(T - thrust_alloc, 0) / (qbar S CD_brake_max) once the throttle is
        at idle (T: the idle propeller's measured thrust, negative while it windmills), else 0;
        thrust_alloc is faded out towards the airspeed floor (ap/thrust-alloc-lbs), so braking
        never takes the aircraft below it </description>
      <function>
        <quotient>
          <ifthen>
            <le> <property> ap/throttle-out-norm </property> <value> 0.001 </value> </le>
            <max> <product> <value> -1 </value> <property> ap/thrust-error-lbs </property> </product> <value> 0 </value> </max>
            <value> 0 </value>
          </ifthen>
          <max>
            <product> <property> aero/qbar-psf </property> <property> metrics/Sw-sqft </property> <property> uav/cd-brake-max </property> </product>
            <value> 0.01 </value>
          </max>
        </quotient>
      </function>
      <clipto> <min> 0 </min> <max> 1 </max> </clipto>
    </fcs_function>
  </channel>

  <channel name="altitude" execrate="2">
    <fcs_function name="ap/h-error-ft">
      <function> <difference> <property> ap/h-cmd-ft </property> <property> position/h-sl-ft </property> </difference> </function>
    </fcs_function>
    <fcs_function name="ap/alt-windup">
      <function>
        <or>
          <ge> <abs> <property> ap/elevator-out-norm </property> </abs> <value> 0.999 </value> </ge>
          <eq> <property> ap/alpha-limiting </property> <value> 1 </value> </eq>
          <eq> <property> ap/engaged </property> <value> 0 </value> </eq>
        </or>
      </function>
    </fcs_function>
    <pid name="ap/alt-integral-fps">
      <input> ap/h-error-ft </input>
      <kp> 0 </kp> <ki> ap/gain/alt-ki-per-s2 </ki> <kd> 0 </kd>
      <trigger> ap/alt-windup </trigger>
      <clipto> <min> -10 </min> <max> 10 </max> </clipto>
    </pid>
    <fcs_function name="ap/gamma-cmd-rad">
      <function>
        <quotient>
          <sum>
            <property> ap/hdot-ff-fps </property>
            <product> <property> ap/gain/alt-kh-per-s </property> <property> ap/h-error-ft </property> </product>
            <property> ap/alt-integral-fps </property>
            <product>
              <value> -1 </value> <property> ap/gain/speed-protect-per-s </property>
              <max> <difference> <property> ap/vt-floor-fps </property> <property> velocities/vt-fps </property> </difference> <value> 0 </value> </max>
            </product>
          </sum>
          <max> <property> velocities/vt-fps </property> <value> 10 </value> </max>
        </quotient>
      </function>
      <clipto> <min> -ap/gain/gamma-max-rad </min> <max> ap/gain/gamma-max-rad </max> </clipto>
    </fcs_function>
    <fcs_function name="ap/pitch-cmd-rad">
      <function>
        <sum>
          <property> ap/gamma-cmd-rad </property>
          <product> <property> ap/alpha-ff-rad </property> <cos> <property> attitude/phi-rad </property> </cos> </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/pitch-error-rad">
      <function> <difference> <property> attitude/theta-rad </property> <property> ap/pitch-cmd-rad </property> </difference> </function>
    </fcs_function>
    <pid name="ap/pitch-integral-norm">
      <input> ap/pitch-error-rad </input>
      <kp> 0 </kp> <ki> ap/gain/pitch-ki-per-rad-s </ki> <kd> 0 </kd>
      <trigger> ap/alt-windup </trigger>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </pid>
    <fcs_function name="ap/q-turn-rad_sec">
      <function>
        <quotient>
          <product>
            <property> accelerations/gravity-ft_sec2 </property>
            <tan> <property> attitude/phi-rad </property> </tan>
            <sin> <property> attitude/phi-rad </property> </sin>
          </product>
          <max> <property> velocities/vt-fps </property> <value> 10 </value> </max>
        </quotient>
      </function>
    </fcs_function>
    <fcs_function name="ap/alpha-excess-rad">
      <description> How far the predicted angle of attack (alpha plus ap/gain/alpha-lead-s times its
        rate) is above the limiter's threshold, the stall angle less ap/gain/alpha-margin-rad
        (negative below it) </description>
      <function>
        <difference>
          <sum>
            <property> aero/alpha-rad </property>
            <product> <property> ap/gain/alpha-lead-s </property> <property> aero/alphadot-rad_sec </property> </product>
          </sum>
          <difference> <property> uav/alpha-stall-rad </property> <property> ap/gain/alpha-margin-rad </property> </difference>
        </difference>
      </function>
    </fcs_function>
    <fcs_function name="ap/elevator-floor-norm">
      <description> The alpha limiter: the least elevator (most nose-up) allowed,
        k_alpha (alpha + tau alphadot - alpha_lim). It is -1 (no restriction) 1/k_alpha below the
        threshold, 0 at it, nose down above it; k_alpha = 0 switches the limiter off. </description>
      <function>
        <ifthen>
          <gt> <property> ap/gain/alpha-limit-per-rad </property> <value> 0 </value> </gt>
          <product> <property> ap/gain/alpha-limit-per-rad </property> <property> ap/alpha-excess-rad </property> </product>
          <value> -1 </value>
        </ifthen>
      </function>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </fcs_function>
    <fcs_function name="ap/elevator-pid-norm">
      <function>
        <sum>
          <product> <property> ap/gain/pitch-kp-per-rad </property> <property> ap/pitch-error-rad </property> </product>
          <property> ap/pitch-integral-norm </property>
          <product>
            <property> ap/gain/pitch-kq-s </property>
            <difference> <property> velocities/q-rad_sec </property> <property> ap/q-turn-rad_sec </property> </difference>
          </product>
        </sum>
      </function>
    </fcs_function>
    <fcs_function name="ap/alpha-limiting">
      <description> 1 while the alpha limiter overrides the pitch loop (the pitch and altitude integrators hold) </description>
      <function>
        <gt> <property> ap/elevator-floor-norm </property> <property> ap/elevator-pid-norm </property> </gt>
      </function>
    </fcs_function>
    <fcs_function name="ap/elevator-out-norm">
      <description> The pitch loop's elevator, but never more nose-up than the alpha limiter allows </description>
      <function>
        <max> <property> ap/elevator-pid-norm </property> <property> ap/elevator-floor-norm </property> </max>
      </function>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </fcs_function>
  </channel>

  <channel name="bank" execrate="2">
    <fcs_function name="ap/roll-error-rad">
      <function> <difference> <property> ap/roll-cmd-rad </property> <property> attitude/phi-rad </property> </difference> </function>
    </fcs_function>
    <fcs_function name="ap/roll-windup">
      <function>
        <or>
          <ge> <abs> <property> ap/aileron-out-norm </property> </abs> <value> 0.999 </value> </ge>
          <eq> <property> ap/engaged </property> <value> 0 </value> </eq>
        </or>
      </function>
    </fcs_function>
    <pid name="ap/roll-integral-norm">
      <input> ap/roll-error-rad </input>
      <kp> 0 </kp> <ki> ap/gain/roll-ki-per-rad-s </ki> <kd> 0 </kd>
      <trigger> ap/roll-windup </trigger>
      <clipto> <min> -0.5 </min> <max> 0.5 </max> </clipto>
    </pid>
    <fcs_function name="ap/aileron-out-norm">
      <function>
        <sum>
          <product> <property> ap/gain/roll-kp-per-rad </property> <property> ap/roll-error-rad </property> </product>
          <property> ap/roll-integral-norm </property>
          <product> <value> -1 </value> <property> ap/gain/roll-kp-s </property> <property> velocities/p-rad_sec </property> </product>
        </sum>
      </function>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </fcs_function>
    <fcs_function name="ap/r-turn-rad_sec">
      <function>
        <quotient>
          <product>
            <property> accelerations/gravity-ft_sec2 </property>
            <sin> <property> attitude/phi-rad </property> </sin>
          </product>
          <max> <property> velocities/vt-fps </property> <value> 10 </value> </max>
        </quotient>
      </function>
    </fcs_function>
    <fcs_function name="ap/rudder-out-norm">
      <function>
        <sum>
          <product> <property> ap/gain/yaw-kbeta-per-rad </property> <property> aero/beta-rad </property> </product>
          <product>
            <value> -1 </value> <property> ap/gain/yaw-kr-s </property>
            <difference> <property> velocities/r-rad_sec </property> <property> ap/r-turn-rad_sec </property> </difference>
          </product>
        </sum>
      </function>
      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </fcs_function>
  </channel>
</system>
