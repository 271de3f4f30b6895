<mujoco model="sedan scene">
  <include file="sedan.xml"/>
  <statistic center="0 0 0.6" extent="4"/>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" rgba="0.4 0.4 0.4 1" contype="1" conaffinity="1"/>
  </worldbody>
</mujoco>
