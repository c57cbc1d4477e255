"""A picture of a scene: designed (grey) and estimated (coloured) cable routes in 3-D.

Shared by ``loom eval scene --plot`` and the scene job's overlay; it returns PNG bytes so that
the callers decide where they go.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import numpy as np

from perception.scene.identify import Identification
from perception.scene.network import SceneNet
from schemas.scene import DesignedRoute

__all__ = ["scene_png"]


def scene_png(
    net: SceneNet, found: Sequence[Identification], designed: Sequence[DesignedRoute]
) -> bytes:
    """Draw the designed routes and the routes identified with them (Matplotlib, Agg).

    Parameters
    ----------
    net : SceneNet
        The scene route network; its routes carry the estimated polylines.
    found : sequence of Identification
        Which route each designed cable was given; an identified one is drawn solid, a
        nearest candidate that was not identified dotted.
    designed : sequence of DesignedRoute
        The designed cables, drawn grey.

    Returns
    -------
    bytes
        A PNG image (x right, z into the picture, y up, metres).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(12, 9))
    ax = fig.add_subplot(projection="3d")
    routes = {r.id: r for r in net.routes}
    cmap = plt.get_cmap("tab20")
    for k, d in enumerate(designed):
        line = np.asarray(d.polyline, float)
        ax.plot(line[:, 0], line[:, 2], line[:, 1], color="0.7", lw=3, alpha=0.7)
        match = next((c for c in found if c.cable == d.id and c.route is not None), None)
        if match is not None and match.route is not None:
            pts = routes[match.route].polyline
            style = "-" if match.identified else ":"
            ax.plot(pts[:, 0], pts[:, 2], pts[:, 1], style, color=cmap(k % 20), lw=1.2, label=d.id)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    ax.set_zlabel("y (m, up)")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    ax.set_title("designed (grey) and estimated routes")
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()
