"""Plant data, apart from the physics: labelled clouds, LAST-Straw files, the generator, per-leaf meshes.

* :mod:`~leafnbv.sim.plant.cloud`: :class:`PlantCloud` and the LAST-Straw class codes;
* :mod:`~leafnbv.sim.plant.io`: ``.xyz`` and PLY reading and writing (millimetres at the file, metres inside);
* :mod:`~leafnbv.sim.plant.stages`: the dataset's growth-stage figures;
* :mod:`~leafnbv.sim.plant.organs` and :mod:`~leafnbv.sim.plant.generator`: procedural strawberry plants;
* :mod:`~leafnbv.sim.plant.meshing`: per-leaf Poisson meshes, their fallbacks and cache.
"""
