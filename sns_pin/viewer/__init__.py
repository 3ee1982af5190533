"""The meshcat viewer: trajectory animations, self-contained HTML, live view."""

from sns_pin.viewer.scene import LiveViewer, RobotScene, build_animation, export_html, serve_trajectory
from sns_pin.viewer.server import LOCALHOST, ViewerServer

__all__ = [
    "LOCALHOST",
    "LiveViewer",
    "RobotScene",
    "ViewerServer",
    "build_animation",
    "export_html",
    "serve_trajectory",
]
