<mujoco model="rrps 3-(rR)PS, Configuration I (alpha = 0 deg, beta = 54.7356 deg)">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.0001" gravity="0 0 -10" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <geom type="cylinder" pos="0 0 -0.005" size="0.25 0.005" rgba="0.7 0.7 0.7 0.5"/>
    <body name="lower1" pos="0.25 0 0" quat="0.95137730618860605 0.055942039050917651 -0.30238314214077072 0.017780463582578537">
      <joint name="hinge1" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0.089999999999999997" mass="0.16600000000000001" diaginertia="0.00044923750000000002 0.00044923750000000002 2.075e-06"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.17999999999999999" size="0.0050000000000000001" rgba="0.3 0.3 0.8 1"/>
      <body name="upper1">
        <joint name="slide1" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.12287723466344941" mass="0.16600000000000001" diaginertia="0.00055566770833333353 0.00055566770833333353 4.66875e-06"/>
        <geom type="capsule" fromto="0 0 0.022877234663449403 0 0 0.22287723466344941" size="0.0074999999999999997" rgba="0.8 0.5 0.2 1"/>
        <site name="tip1" pos="0 0 0.22287723466344941" size="0.006"/>
      </body>
    </body>
    <body name="lower2" pos="-0.12499999999999994 0.21650635094610968 0" quat="0.48522378034461622 0.24583274345812484 -0.17965994613784322 0.81966239939726326">
      <joint name="hinge2" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0.089999999999999997" mass="0.16600000000000001" diaginertia="0.00044923750000000002 0.00044923750000000002 2.075e-06"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.17999999999999999" size="0.0050000000000000001" rgba="0.3 0.3 0.8 1"/>
      <body name="upper2">
        <joint name="slide2" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.16113601972783423" mass="0.16600000000000001" diaginertia="0.00055566770833333353 0.00055566770833333353 4.66875e-06"/>
        <geom type="capsule" fromto="0 0 0.061136019727834223 0 0 0.26113601972783423" size="0.0074999999999999997" rgba="0.8 0.5 0.2 1"/>
        <site name="tip2" pos="0 0 0.26113601972783423" size="0.006"/>
      </body>
    </body>
    <body name="lower3" pos="-0.12500000000000011 -0.21650635094610959 0" quat="-0.47047104905422982 0.27300704527517372 0.13279463755703497 0.82854675756291962">
      <joint name="hinge3" type="hinge" axis="1 0 0"/>
      <inertial pos="0 0 0.089999999999999997" mass="0.16600000000000001" diaginertia="0.00044923750000000002 0.00044923750000000002 2.075e-06"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.17999999999999999" size="0.0050000000000000001" rgba="0.3 0.3 0.8 1"/>
      <body name="upper3">
        <joint name="slide3" type="slide" axis="0 0 1"/>
        <inertial pos="0 0 0.08234611247677856" mass="0.16600000000000001" diaginertia="0.00055566770833333353 0.00055566770833333353 4.66875e-06"/>
        <geom type="capsule" fromto="0 0 -0.017653887523221445 0 0 0.18234611247677857" size="0.0074999999999999997" rgba="0.8 0.5 0.2 1"/>
        <site name="tip3" pos="0 0 0.18234611247677857" size="0.006"/>
      </body>
    </body>
    <body name="platform" pos="-0.0027914694296496192 -0.026120542763485396 0.18072442922299728" quat="0.98877107793604224 0.14943813247359922 0 0">
      <freejoint name="platform"/>
      <inertial pos="0 0 0" mass="1.5" diaginertia="0.0029421874999999999 0.0029421874999999999 0.005859375"/>
      <geom type="mesh" mesh="plate" rgba="0.2 0.7 0.3 1"/>
    </body>
  </worldbody>
  <asset>
    <mesh name="plate" vertex="0.125 0 0 -0.062499999999999972 0.10825317547305484 0 -0.062500000000000056 -0.1082531754730548 0 0.125 0 0.01 -0.062499999999999972 0.10825317547305484 0.01 -0.062500000000000056 -0.1082531754730548 0.01"/>
  </asset>
  <equality>
    <connect name="sphere1" body1="platform" body2="upper1" anchor="0.125 0 0" solref="0.0005 1" solimp="0.98999999999999999 0.999 0.001 0.5 2"/>
    <connect name="sphere2" body1="platform" body2="upper2" anchor="-0.062499999999999972 0.10825317547305484 0" solref="0.0005 1" solimp="0.98999999999999999 0.999 0.001 0.5 2"/>
    <connect name="sphere3" body1="platform" body2="upper3" anchor="-0.062500000000000056 -0.1082531754730548 0" solref="0.0005 1" solimp="0.98999999999999999 0.999 0.001 0.5 2"/>
  </equality>
  <actuator>
    <motor name="motor1" joint="slide1" gear="1"/>
    <motor name="motor2" joint="slide2" gear="1"/>
    <motor name="motor3" joint="slide3" gear="1"/>
  </actuator>
</mujoco>
