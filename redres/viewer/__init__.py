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

from importlib import import_module

from ..exceptions import ViewerError as ViewerError  # re-exported

_PLACES = {
    "RobotScene": "scene", "Trajectory": "playback", "ViewerServer": "server", "animation": "playback",
    "check_plan": "view", "condition_color": "colormap", "play": "playback", "show": "view", "write_html": "page",
}
__all__ = sorted([*_PLACES, "ViewerError"])


def __getattr__(name: str):
    """Import on first use, so that ``redres view --help`` and the command line need no meshcat."""
    if name in _PLACES:
        return getattr(import_module(f".{_PLACES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
