"""Figures of the paper (2-7), of the notebooks, and drawings of the robot.

Every function returns a :class:`matplotlib.figure.Figure` (not attached to
pyplot) and leaves showing or saving it to the caller; :func:`save` writes
PNG and PDF atomically, with fixed metadata (see :mod:`mobman.io`). The
notebooks and ``python -m mobman reproduce`` call the same functions. In a notebook, ``%matplotlib inline`` makes a
returned Figure display as an image.

=====================  ==================================================
module                 figures
=====================  ==================================================
``_base``              styles, :func:`draw_robot`, :func:`save`
``paper_figures``      Figs. 1-7: robot, paths, convergence; the Euler
                       sweep of the paper's runs
``sections``           Sections 2-3: basis, motions, steps, harmonics,
                       dexterity and Lyapunov function along runs
``beyond``             atlas maps, damping, animation
``robot``              any robot's planned motion, through its drawing
``routes``             the cost of the Jacobian by its two routes
``scene``              a scene from above; atlas maps in a scene
=====================  ==================================================
"""

from ._base import (BODY_HALF_WIDTH, COLOURS, DRAWN_LENGTH, LABELS,
                    PATH_MARGIN, PATH_MIN_SPAN, STYLES, atomic_write,
                    draw_robot, save, save_all, save_figure)
from .beyond import OUTCOMES, animation, atlas_figure, damping_figure
from .paper_figures import (CAPTIONS, coinciding, convergence_figure,
                            euler_sweep_figure, paper_figures, paths_figure,
                            robot_figure)
from .peers import peer_motions_figure, success_maps_figure  # noqa: F401
from .robot import robot_motion_figure, robot_snapshots  # noqa: F401
from .routes import jacobian_routes_figure  # noqa: F401
from .scene import (atlas_maps, draw_scene, scene_figure,  # noqa: F401
                    scene_panels, separate_labels)
from .sections import (basis_figure, dexterity_figure, harmonics_figure,
                       lyapunov_figure, motions_figure, steps_figure)

__all__ = ["draw_robot", "robot_figure", "paths_figure", "convergence_figure",
           "paper_figures", "coinciding", "euler_sweep_figure", "save", "save_all", "save_figure", "atomic_write",
           "CAPTIONS",
           "atlas_figure", "animation", "damping_figure", "OUTCOMES",
           "basis_figure", "motions_figure", "steps_figure",
           "harmonics_figure", "dexterity_figure", "lyapunov_figure",
           "robot_motion_figure", "robot_snapshots", "jacobian_routes_figure",
           "scene_figure", "atlas_maps", "draw_scene", "scene_panels",
           "separate_labels", "peer_motions_figure", "success_maps_figure"]
