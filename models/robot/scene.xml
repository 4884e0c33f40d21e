<!-- Construction robot on a 40 m x 40 m floor (mujoco_menagerie scene style). -->
<mujoco model="construction_robot_scene">
  <include file="robot.xml"/>

  <statistic center="1.0 0 1.0" extent="6"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="140" elevation="-25" offwidth="1920" offheight="1080"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
              reflectance="0.2"/>
  </asset>

  <worldbody>
    <!-- Directional light, no shadows (shadows dominate render cost, notes section 4). -->
    <light name="sun" pos="0 0 10" dir="0 0 -1" directional="true" castshadow="false"/>
    <!-- Floor 40 m x 40 m (half sizes 20 x 20). contype=1 conaffinity=1: the robot's collision
         geoms (contype=2 conaffinity=4) never touch it. -->
    <geom name="floor" type="plane" size="20 20 0.05" material="groundplane" contype="1"
          conaffinity="1"/>
    <camera name="overview" pos="6.5 -6.5 4.5" xyaxes="0.707 0.707 0 -0.33 0.33 0.884"/>
  </worldbody>
</mujoco>
