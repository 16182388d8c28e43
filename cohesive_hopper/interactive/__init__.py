"""The interactive hopper: the experiment without a window, and the pygame window around it.

* :mod:`~cohesive_hopper.interactive.session`: :class:`Session`, the experiment without a window
  (fixed-step clock, tilt, cohesion, refill, clog detection; phases on the engine's constants);
* :mod:`~cohesive_hopper.interactive.settings`: the scene (:func:`default_params`, whose defaults
  ``cohesive-hopper play`` takes) and the values the keys and sliders step through;
* :mod:`~cohesive_hopper.interactive.widgets`: the window's slider and recorder;
* :mod:`~cohesive_hopper.interactive.app`: :class:`HopperApp`, the pygame window around a session
  (``cohesive-hopper play``, or ``python -m cohesive_hopper.interactive.app``).

May import: :mod:`cohesive_hopper.model`, :mod:`cohesive_hopper.engine`,
:mod:`cohesive_hopper.analysis` and :mod:`cohesive_hopper.render` (pygame only in the app, through
the renderer's lazy import); never campaigns or the command line (``tests/test_architecture.py``).
"""
