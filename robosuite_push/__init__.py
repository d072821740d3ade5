"""robosuite-push: a Panda in robosuite imitates a box push seen in a video.

Importing the package registers the ``PushBox`` task with robosuite::

    import robosuite, robosuite_push
    env = robosuite.make("PushBox", robots="Panda", controller_configs=robosuite_push.controller_config())
"""

__version__ = "0.1.0"

from robosuite_push._robosuite import import_robosuite  # noqa: E402

import_robosuite()

from robosuite_push.env.push_box import PushBox  # noqa: F401  (defining the class registers it)
from robosuite_push.env.factory import CONTROLLER_CONFIG_PATH, controller_config  # noqa: F401

