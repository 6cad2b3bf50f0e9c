<!-- Spatial insertion scene: the robot in zero gravity. The options are the planar scene's (docs/contact.md,
     docs/model.md): RK4 at 1 ms (linear momentum to round-off needs RK4), elliptic cones, impratio 100,
     solver tolerance 1e-13 (with contact the constraint solver's residual sets the momentum drift: at the planar
     1e-10 a controlled run of spatial 5.1 with 7.35 N of friction drifted 9.9e-10 kg m/s while sliding through the
     pads, at 1e-13 2.0e-12, with the same solver iterations).
     noslip: the hole's static holds are the pads' contact friction solved without soft-contact creep; the
     fixture (spacerobot_mj/sim/spatial_friction.py) runs these 5 iterations only while a static limit applies. -->
<mujoco model="spatial_robot_scene">
  <include file="spatial_robot.xml"/>

  <option timestep="0.001" integrator="RK4" cone="elliptic" impratio="100" gravity="0 0 0"
          tolerance="1e-13" noslip_iterations="5" noslip_tolerance="1e-12">
    <flag gravity="disable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="960" azimuth="-60" elevation="-25"/>
    <quality offsamples="0"/>
    <headlight ambient="0.15 0.15 0.15" diffuse="0.25 0.25 0.25" specular="0.05 0.05 0.05"/>
  </visual>

  <worldbody>
    <light name="key" pos="0.5 3 3" dir="-0.1 -0.6 -0.8" directional="false" diffuse="0.75 0.75 0.72"
           specular="0.2 0.2 0.2" attenuation="0.4 0.2 0"/>
    <light name="sun" pos="0 0 6" dir="0 0 -1" directional="true" diffuse="0.25 0.25 0.27" specular="0 0 0"/>
    <!-- tracking: follows the system's centre of mass; an oblique view of the carrier, the arm and the hole from
         front right above. hole_closeup: on the carrier (it moves with it), 0.25 m in front of the mouth and
         above it, looking into the bore through the carrier's cut-away window. -->
    <camera name="tracking" mode="trackcom" pos="2.6 2.6 5.2" xyaxes="0.933 0 -0.359 -0.105 0.956 -0.272"/>
  </worldbody>
</mujoco>
