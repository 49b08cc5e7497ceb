<?xml version="1.0"?>
<!--
  paper_uav propeller: 0.5 m (about 20 x 20 in) fixed-pitch, two blades.

  C_THRUST and C_POWER against advance ratio J = V / (n D) are a smooth generic high-pitch
  shape (peak efficiency about 0.83 near J = 0.8), written for this project, extended past
  zero thrust (J about 1.1) into the windmilling region (C_POWER < 0 beyond J about 1.3), where
  the air drives the propeller: there it produces drag, which is what braking with a closed
  throttle relies on.

  Inertia: at least about 5e-3 kg m^2 is needed for trim to succeed (measured with jsbsim 1.3.3
  on a prototype); 6e-3 kg m^2 is a 0.5 m wooden/composite propeller plus the motor's rotor.
-->
<propeller name="paper_uav_prop">
  <ixx unit="KG*M2"> 6.0e-3 </ixx>
  <diameter unit="M"> 0.5 </diameter>
  <numblades> 2 </numblades>
  <constspeed> 0 </constspeed>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.0   0.090
      0.2   0.082
      0.4   0.068
      0.6   0.050
      0.8   0.030
      1.0   0.010
      1.2  -0.010
      1.4  -0.030
      1.6  -0.048
      2.0  -0.080
      3.0  -0.140
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      0.0   0.045
      0.2   0.045
      0.4   0.042
      0.6   0.037
      0.8   0.029
      1.0   0.019
      1.2   0.006
      1.4  -0.008
      1.6  -0.022
      2.0  -0.050
      3.0  -0.120
    </tableData>
  </table>
</propeller>
