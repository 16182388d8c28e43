"""Rendering through a draw protocol: the scene becomes primitives, a backend draws them.

:func:`~cohesive_hopper.render.scene.build_scene` turns a simulator state into a
:class:`~cohesive_hopper.render.scene.Scene` of primitives (wall segments, droplet circles with
colours, overlay text lines). Two backends draw a scene, each with a single code path shared by
every caller (the Gymnasium environment and the interactive program):

* :func:`~cohesive_hopper.render.raster.rasterize`: pure NumPy, returns an ``[H, W, 3]`` uint8
  frame with no display and no optional dependency (headless servers, CI, video recording);
* :func:`~cohesive_hopper.render.pygame_draw.draw`: onto a pygame surface (pygame is imported
  lazily; ``pip install cohesive-hopper[render]``).

The physics library itself never imports this package. ``clusters`` is
:func:`cohesive_hopper.analysis.arches.clusters`, re-exported.

May import: :mod:`cohesive_hopper.model`, :mod:`cohesive_hopper.engine` and
:mod:`cohesive_hopper.analysis`; never campaigns, interactive or the command line
(``tests/test_architecture.py``). pygame is imported only in
:mod:`~cohesive_hopper.render.pygame_draw`, lazily.
"""

from .raster import rasterize
from .scene import Scene, build_scene, clusters, world_to_pixel

__all__ = ["Scene", "build_scene", "clusters", "rasterize", "world_to_pixel"]
