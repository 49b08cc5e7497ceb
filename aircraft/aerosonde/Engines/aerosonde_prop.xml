<?xml version="1.0"?>
<!--
  Aerosonde propeller: 20 in (0.508 m) two-blade, for JSBSim's FGPropeller.

  Source: R. W. Beard and T. W. McLain, "Small Unmanned Aircraft: Theory and Practice", 2012,
  supplement "Propeller thrust and torque" (T. McLain, uavbook.byu.edu addendum to chapter 4;
  the book's aerosonde_parameters.py): D_prop = 20 in, and quadratic fits of the thrust and
  torque coefficients in the advance ratio J = V_a / (n D) = 2 pi V_a / (Omega D):
    C_T(J) = C_T0 + C_T1 J + C_T2 J^2,  C_T0 = 0.09357, C_T1 = -0.06044, C_T2 = -0.1079
    C_Q(J) = C_Q0 + C_Q1 J + C_Q2 J^2,  C_Q0 = 0.005230, C_Q1 = 0.004970, C_Q2 = -0.01664
  with T = rho n^2 D^4 C_T and Q = rho n^2 D^5 C_Q (n in rev/s). JSBSim's C_POWER is
  P / (rho n^3 D^5) = 2 pi C_Q, tabulated below.

  Windmilling region: C_T < 0 beyond J = 0.692 and C_Q (so C_POWER) < 0 beyond J = 0.730: the
  air drives the propeller and the motor brakes (or regenerates). The tables run to J = 1.2;
  above J of about 0.9 they are the quadratic fit extrapolated (the addendum's fit data end
  there), which is a modelling assumption, documented, not a measurement. JSBSim clamps
  beyond the last row.

  ixx (a numerical concession, measured with jsbsim 1.3.3): a real 20 in propeller of about
  0.09 kg has (1/12) m D^2 = 1.9e-3 kg m^2 and the outrunner's rotor adds about 0.3e-3, so
  I_real = 2.2e-3 kg m^2. JSBSim's trim (FGPropulsion::GetSteadyState) integrates the RPM with
  0.5 s explicit Euler steps, which with this stiff motor (back-EMF damping Kt^2/R = 0.103 N m s,
  Engines/aerosonde_motor.xml) converges only for I > 0.027 kg m^2: with 2.2e-3 to 2e-2 every
  trim failed ("udot doesn't appear to be trimmable"). The model therefore uses 3.5e-2 kg m^2.
  Side effects, both handled or documented: (1) the propeller's gyroscopic moment would be 16
  times too large (it saturated the elevator in turn trims), so aerosonde.xml removes the
  excess fraction 1 - 2.2e-3 / 3.5e-2 = 0.937 of it (uav/prop-gyro-removed-fraction);
  (2) the RPM responds to throttle with a time constant of about I / (Kt^2/R) = 0.3 s instead of
  0.02 s, slow for a propeller but fast against the airspeed dynamics (about 15 s).
-->
<propeller name="aerosonde_prop">
  <ixx unit="KG*M2"> 3.5e-2 </ixx>
  <diameter unit="IN"> 20 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>

  <table name="C_THRUST" type="internal">
    <tableData>
         0.00    0.093570
         0.05    0.090278
         0.10    0.086447
         0.15    0.082076
         0.20    0.077166
         0.25    0.071716
         0.30    0.065727
         0.35    0.059198
         0.40    0.052130
         0.45    0.044522
         0.50    0.036375
         0.55    0.027688
         0.60    0.018462
         0.65    0.008696
         0.70   -0.001609
         0.75   -0.012454
         0.80   -0.023838
         0.85   -0.035762
         0.90   -0.048225
         0.95   -0.061228
         1.00   -0.074770
         1.05   -0.088852
         1.10   -0.103473
         1.15   -0.118634
         1.20   -0.134334
    </tableData>
  </table>

  <table name="C_POWER" type="internal">
    <tableData>
         0.00    0.032861
         0.05    0.034161
         0.10    0.034938
         0.15    0.035193
         0.20    0.034924
         0.25    0.034133
         0.30    0.032820
         0.35    0.030983
         0.40    0.028624
         0.45    0.025742
         0.50    0.022337
         0.55    0.018409
         0.60    0.013959
         0.65    0.008986
         0.70    0.003490
         0.75   -0.002529
         0.80   -0.009070
         0.85   -0.016135
         0.90   -0.023722
         0.95   -0.031831
         1.00   -0.040464
         1.05   -0.049619
         1.10   -0.059297
         1.15   -0.069498
         1.20   -0.080221
    </tableData>
  </table>
</propeller>
