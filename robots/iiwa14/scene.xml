<!-- For looking at the arm alone: python -m mujoco.viewer --mjcf robots/iiwa14/scene.xml
     The simulator's scenes are composed in scenes/builder.py and never include this file. -->
<mujoco model="iiwa14 scene">
  <include file="iiwa14.xml"/>
  <option timestep="0.00025" integrator="implicitfast"/>
  <worldbody>
    <light pos="0.5 -0.5 2" dir="-0.2 0.2 -1"/>
    <geom name="floor" type="plane" size="2 2 0.05" rgba="0.85 0.85 0.82 1"/>
  </worldbody>
</mujoco>
