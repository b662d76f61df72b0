<mujoco model="rotary stage scene">
  <include file="rotary_stage.xml"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1" directional="true"/>
    <geom name="floor" size="0.5 0.5 0.05" type="plane" rgba="0.3 0.35 0.4 1"/>
  </worldbody>
</mujoco>
