<mujoco model="afp head scene">
  <include file="afp_head.xml"/>
  <worldbody>
    <light pos="0 0 1" dir="0 0 -1" directional="true"/>
  </worldbody>
</mujoco>
