<!--
  The render-only world around tipcue's satellites (tipcue.render.build_scene_model): the Earth,
  a chase camera, lights and visual settings. No physics happens in it: the satellites
  (models/satellite.xml, attached S times with prefix "sat{i}/" exactly as the physics model has
  them) take their attitude and wheel angles from the simulation, their positions from the
  ephemeris.

  World frame: ECI axes, origin at the Earth's centre, lengths in scene metres. The Earth and the
  orbits are drawn at EARTH_SCALE = 1e-3 (1 scene metre = 1 km: the Earth's radius is 6378 scene
  metres, an 800 km orbit 800 scene metres above it); the satellites at true size (1.6 m), so they
  are magnified 1000 times against the Earth. Directions from a satellite are exact; a camera a few
  metres from a satellite sees the Earth as from a few kilometres away (0.7 % of the altitude).

  The Earth mesh (a UV sphere, ECEF axes, texture coordinates on an equirectangular map) is added
  in Python; the "earth" mocap body turns it by the Earth rotation angle. The texture is NASA's
  Blue Marble: Next Generation (public domain), see models/EARTH_TEXTURE.md.
-->
<mujoco model="tipcue_scene">
  <compiler angle="radian" autolimits="true"/>
  <statistic extent="10" center="0 0 0"/>

  <visual>
    <!-- offwidth/offheight are set to the renderer's size in Python. -->
    <global fovy="40" offwidth="640" offheight="480"/>
    <!-- No shadow map and no multisampling: software OpenGL (llvmpipe) pays for both per pixel. -->
    <quality shadowsize="0" offsamples="0" numslices="24" numstacks="12"/>
    <!-- znear, zfar are fractions of statistic/extent: 5 cm to 30 km (the Earth's far side is 14 km away). -->
    <map znear="0.005" zfar="3000" haze="0"/>
    <headlight ambient="0.25 0.25 0.25" diffuse="0.4 0.4 0.4" specular="0.05 0.05 0.05"/>
    <rgba haze="0 0 0 1" fog="0 0 0 1"/>
  </visual>

  <asset>
    <texture name="earth" type="2d" file="earth_bluemarble_2048.png"/>
    <material name="earth" texture="earth" specular="0" shininess="0" reflectance="0" emission="0.1"/>
  </asset>

  <worldbody>
    <!-- The Sun: a directional light; its direction (ECI) is set per frame from the epoch. -->
    <light name="sun" mode="fixed" type="directional" dir="-1 0 0" castshadow="false"
           diffuse="0.7 0.7 0.67" specular="0.2 0.2 0.2" ambient="0 0 0"/>
    <body name="earth" mocap="true">
      <!-- the mesh geom "earth" is added here in Python -->
    </body>
    <body name="chase" mocap="true">
      <camera name="chase" fovy="50"/>
    </body>
  </worldbody>
</mujoco>
