<!--
  AscTec Hummingbird quadrotor ("+" configuration), CE-Nav's own model.
  Numbers from the RotorS simulator's hummingbird description (ethz-asl/rotors_simulator,
  rotors_description/urdf/hummingbird.xacro, Apache-2.0; there taken from Wang et al.,
  "Novel Dynamic Inversion Architecture Design for Quadrocopter Control"):
    airframe mass 0.68 kg, rotor mass 0.009 kg (x4), arm length 0.17 m, body 0.1 x 0.1 x 0.12 m,
    body inertia diag(0.007, 0.007, 0.012) kg m^2, rotor radius 0.1 m, rotor offset 0.01 m,
    motor constant k_f = 8.54858e-06 kg m (thrust F = k_f w^2), max rotor speed 838 rad/s
    (F_max = k_f 838^2 = 6.0 N per rotor), moment constant k_m = 0.016 m (yaw drag torque
    = k_m F), rotor time constant up 0.0125 s (used as the first-order thrust lag).
  Rotors: 0 front (+x, cw), 1 left (+y, ccw), 2 back (-x, cw), 3 right (-y, ccw).
  Inertia below: the airframe's plus the four rotors as point masses at the arm tips,
  m_tot = 0.68 + 4 * 0.009 = 0.716 kg, Ixx = Iyy = 0.007 + 2 * 0.009 * 0.17^2 = 0.00752,
  Izz = 0.012 + 4 * 0.009 * 0.17^2 = 0.01304 kg m^2.
  Actuator ctrl = rotor thrust [N]; gear (0 0 1 0 0 +-k_m) applies it along the rotor axis with
  the rotor's reaction torque on the body: +k_m F for a cw rotor, -k_m F for a ccw one.
-->
<mujoco model="hummingbird">
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <geom contype="1" conaffinity="1" friction="0.8 0.005 0.0001"/>
    <general ctrllimited="true" ctrlrange="0 6.0" dyntype="filter" dynprm="0.0125"
             gaintype="fixed" gainprm="1" biastype="none"/>
  </default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="base" pos="0 0 1">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="0.716" diaginertia="0.00752 0.00752 0.01304"/>
      <geom name="body" type="box" size="0.05 0.05 0.06" mass="0"/>
      <geom name="arm_x" type="capsule" fromto="-0.17 0 0 0.17 0 0" size="0.01" mass="0"/>
      <geom name="arm_y" type="capsule" fromto="0 -0.17 0 0 0.17 0" size="0.01" mass="0"/>
      <geom name="rotor_front" type="cylinder" pos="0.17 0 0.01" size="0.1 0.003" mass="0" rgba="0.8 0.1 0.1 0.5"/>
      <geom name="rotor_left" type="cylinder" pos="0 0.17 0.01" size="0.1 0.003" mass="0" rgba="0.1 0.1 0.8 0.5"/>
      <geom name="rotor_back" type="cylinder" pos="-0.17 0 0.01" size="0.1 0.003" mass="0" rgba="0.1 0.1 0.8 0.5"/>
      <geom name="rotor_right" type="cylinder" pos="0 -0.17 0.01" size="0.1 0.003" mass="0" rgba="0.1 0.1 0.8 0.5"/>
      <site name="rotor0" pos="0.17 0 0.01"/>
      <site name="rotor1" pos="0 0.17 0.01"/>
      <site name="rotor2" pos="-0.17 0 0.01"/>
      <site name="rotor3" pos="0 -0.17 0.01"/>
    </body>
  </worldbody>
  <actuator>
    <general name="thrust0" site="rotor0" gear="0 0 1 0 0 0.016"/>
    <general name="thrust1" site="rotor1" gear="0 0 1 0 0 -0.016"/>
    <general name="thrust2" site="rotor2" gear="0 0 1 0 0 0.016"/>
    <general name="thrust3" site="rotor3" gear="0 0 1 0 0 -0.016"/>
  </actuator>
</mujoco>
