"""The explorer's Dash app: :func:`create_app` builds it, :func:`serve` runs it locally."""
from __future__ import annotations

import socket
import threading
from pathlib import Path

from dash import Dash

from drillstring import DrillStringParams

from .callbacks import register
from .child import start_fork_server
from .jobs import JobRunner
from .layout import page
from .session import ChartRequest, Explorer

__all__ = ["create_app", "serve", "port_problem"]


def create_app(params: DrillStringParams | None = None, request: ChartRequest | None = None) -> Dash:
    """The app with its state (``app.explorer``, ``app.jobs``); the first chart computed."""
    params = params if params is not None else DrillStringParams()
    request = request or ChartRequest()
    explorer, runner = Explorer(params, request), JobRunner()
    app = Dash(__name__, title="drillstring explorer", assets_folder=str(Path(__file__).parent / "assets"),
               update_title=None)
    app.layout = page(params, request)
    register(app, explorer, runner)
    explorer.chart(params, request)          # the page's first chart is ready when it loads
    app.explorer, app.jobs = explorer, runner
    return app


def port_problem(host: str, port: int) -> str | None:
    """Why the app cannot listen on host:port, or None."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            return f"--port {port}: cannot listen on {host}:{port} ({exc.strerror or exc}); allowed is a free port"
    return None


def serve(params: DrillStringParams | None, port: int, host: str = "127.0.0.1",
          request: ChartRequest | None = None) -> None:
    """Build the app, print its address, serve until interrupted."""
    threading.Thread(target=start_fork_server, daemon=True, name="explore-fork-server").start()
    app = create_app(params, request)
    print(f"explore: http://{host}:{port}/ (Ctrl+C stops)", flush=True)
    app.run(host=host, port=port, debug=False, threaded=True)
