"""3-D inspection of robots and plans in meshcat (needs the ``viewer`` extra).

Example:
    >>> import redres
    >>> from redres import viewer
    >>> robot = redres.load("3prrr", variant="3PRRR")
    >>> with viewer.ViewerServer() as server:          # meshcat on localhost, stopped after
    ...     print(server.web_url)
    ...     viewer.show(server, robot, redres.Plan.load("plan.npz"))
    ...     viewer.write_html(server.visualizer, "plan.html")
"""

from ..exceptions import ViewerError
from .colormap import condition_color
from .page import write_html
from .playback import Trajectory, animation, play
from .scene import RobotScene
from .server import ViewerServer
from .view import check_plan, show

__all__ = ["RobotScene", "Trajectory", "ViewerError", "ViewerServer", "animation", "check_plan", "condition_color",
           "play", "show", "write_html"]
