"""The versions of the code and of the model: the bottom of the package, it imports nothing.

:data:`__version__` is re-exported as ``cohesive_hopper.__version__``; :data:`MODEL_REVISION` as
``cohesive_hopper.campaigns.store.MODEL_REVISION``. Both are stored with every trial
(:func:`cohesive_hopper.campaigns.store.version_tag`) and key the cached packings
(:class:`cohesive_hopper.engine.packings.PackingPool`), so modules low in the package read them here
rather than from the package root or the store above them.
"""

__version__ = "0.1.0"

#: Revision of the model behind the stored numbers. Bump it (in the same commit) whenever a
#: change makes the same (parameters, backend, seed) give a different trial: forces, walls,
#: velocity solves, integrators, the protocol (settle / open / clog / removal criteria), the
#: placement or radii draw, seeding, or a calibration constant that is not a field of Params.
#: Pure refactors, speed-ups that agree bit for bit, and new options whose default keeps the
#: old results do not bump it. Stores refuse to mix revisions (see
#: :meth:`cohesive_hopper.campaigns.store.ResultStore.check_versions`).
MODEL_REVISION = 2  # 2: the lens derivative in one division, the redesigned compiled kernel
