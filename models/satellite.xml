<!--
  One tipcue satellite: a 330 kg bus with three reaction wheels, a solar panel and an imager.
  Parameters are BSK-RL 1.3.8's defaults (see docs/design.md and docs/fidelity.md). Attitude only: the bus hangs on a ball
  joint at its centre of mass; the orbit comes from tipcue.orbit.

  Body frame B: the imager's boresight is +z, the solar panel's normal is -z.
  Wheels: hinge joints on body x, y, z at the bus centre of mass, so each adds only its own inertia
  (spin Js = 0.0796 kg m^2, transverse Js / 2). |torque| <= u_max via ctrlrange (build_model writes the
  profile's u_max: 0.4 N m in the paper's, 0.2 in BSK-RL's defaults); the 6000 rpm speed
  limit is enforced by the flight software.
  The S-satellite model is assembled from this file with mujoco.MjSpec (tipcue.attitude.build_model),
  which prefixes each copy "sat{i}/", sets the options below programmatically (RK4 at the chosen
  physics step, contact/constraint/gravity/auto-reset off, plus the force elements this model does
  not have) and, for the physics model, strips geoms, sites, cameras and materials (they only cost
  kinematics); tipcue.attitude.AttitudeSim.make_visual() keeps them for rendering.
  Mass properties are read back from the compiled model (tipcue.attitude.satellite_parameters):
  edit them here, not in Python.
-->
<mujoco model="tipcue_satellite">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="1.0" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" constraint="disable" gravity="disable" autoreset="disable"/>
  </option>

  <visual>
    <quality shadowsize="1024"/>
  </visual>

  <asset>
    <material name="bus_foil" rgba="0.85 0.68 0.25 1" specular="0.6" shininess="0.6"/>
    <material name="panel_cells" rgba="0.10 0.14 0.38 1" specular="0.4" shininess="0.8"/>
    <material name="instrument" rgba="0.15 0.15 0.15 1"/>
    <material name="wheel" rgba="0.75 0.75 0.78 1"/>
    <material name="wheel_mark" rgba="0.85 0.1 0.1 1"/>
    <material name="boresight" rgba="1.0 0.2 0.2 0.8"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" group="1"/>
    <joint damping="0" armature="0" frictionloss="0"/>
    <motor ctrlrange="-0.2 0.2" gear="1"/>
  </default>

  <worldbody>
    <body name="bus" pos="0 0 0">
      <joint name="attitude" type="ball"/>
      <inertial pos="0 0 0" mass="330" diaginertia="82.1 98.4 121.0"/>
      <geom name="bus_box" type="box" size="0.69 0.52 0.79" material="bus_foil"/>
      <!-- Solar panel, 1 m^2, normal -z: a plate beside the bus on a boom along -x. -->
      <geom name="solar_panel" type="box" pos="-1.39 0 -0.6" size="0.5 0.5 0.01" material="panel_cells"/>
      <geom name="panel_boom" type="cylinder" fromto="-0.69 0 -0.6 -0.89 0 -0.6" size="0.03" material="instrument"/>
      <!-- Imager on +z with its boresight site and a camera looking along +z (cameras look down -z). -->
      <geom name="instrument" type="cylinder" pos="0 0 0.89" size="0.15 0.10" material="instrument"/>
      <site name="boresight" pos="0 0 0.99" size="0.02" rgba="1 0.2 0.2 1"/>
      <geom name="boresight_ray" type="cylinder" fromto="0 0 0.99 0 0 4.0" size="0.01" material="boresight" group="3"/>
      <camera name="boresight_cam" pos="0 0 1.0" xyaxes="1 0 0 0 -1 0" fovy="20"/>

      <!-- Reaction wheels at the bus centre of mass (drawn outside it so their spin is visible).
           Their mass is irrelevant (attitude only, at the centre of mass); their inertia is
           HR16-like: spin 0.0796 kg m^2 (50 N m s at 6000 rpm), transverse half of that. -->
      <body name="wheel_x" pos="0 0 0">
        <joint name="wheel_x" type="hinge" axis="1 0 0"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.0796 0.0398 0.0398"/>
        <geom name="wheel_x_disc" type="cylinder" pos="0.74 0 0" zaxis="1 0 0" size="0.2 0.04" material="wheel"/>
        <geom name="wheel_x_mark" type="box" pos="0.79 0 0.12" size="0.01 0.02 0.07" material="wheel_mark"/>
      </body>
      <body name="wheel_y" pos="0 0 0">
        <joint name="wheel_y" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.0398 0.0796 0.0398"/>
        <geom name="wheel_y_disc" type="cylinder" pos="0 0.57 0" zaxis="0 1 0" size="0.2 0.04" material="wheel"/>
        <geom name="wheel_y_mark" type="box" pos="0.12 0.62 0" size="0.07 0.01 0.02" material="wheel_mark"/>
      </body>
      <body name="wheel_z" pos="0 0 0">
        <joint name="wheel_z" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="1.0" diaginertia="0.0398 0.0398 0.0796"/>
        <geom name="wheel_z_disc" type="cylinder" pos="0 0 -0.84" size="0.2 0.04" material="wheel"/>
        <geom name="wheel_z_mark" type="box" pos="0 0.12 -0.89" size="0.02 0.07 0.01" material="wheel_mark"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="wheel_x" joint="wheel_x"/>
    <motor name="wheel_y" joint="wheel_y"/>
    <motor name="wheel_z" joint="wheel_z"/>
  </actuator>
</mujoco>
