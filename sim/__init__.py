"""The simulated world: the pybullet scene, the quadrotor body and its rotors, the depth camera.

* :mod:`~leafnbv.sim.world`: one pybullet client, ground, plant and scene bodies;
* :mod:`~leafnbv.sim.quadrotor`: vehicle figures, rotor model, the body in pybullet;
* :mod:`~leafnbv.sim.camera`: intrinsics, rendering metric depth and leaf labels, sensor noise;
* :mod:`~leafnbv.sim.renderer`: the camera as the planner's ``Renderer``;
* :mod:`~leafnbv.sim.plant`: plant data (clouds, files, generator, meshes), apart from the physics.
"""
