"""The Foxglove layout shipped as ``foxglove_layout.json``: a 3D panel (map,
robots' frames, scans and plans, following ``map``), an image panel with the
heatmap, and a plot of CPR and k = 1 coverage from ``/coverage/metrics``.
It names the topics of up to :data:`ROBOTS` robots (topics of robots a run
does not have are simply absent). ``python -m robocover.ros.layout`` prints
it; the test suite checks the shipped file against it.

The format is the one Foxglove's Layouts menu exports and imports
(``configById`` + ``layout``).
"""

from __future__ import annotations

import json
from typing import Any

from ..render_colours import HEX

ROBOTS = 16
_3D, _IMAGE, _PLOT = "3D!robocover", "Image!heatmap", "Plot!coverage"


def _metric(key: str, label: str, colour: str) -> dict[str, Any]:
    return {
        "value": f'/coverage/metrics.status[0].values[:]{{key=="{key}"}}.value',
        "enabled": True,
        "timestampMethod": "headerStamp",
        "label": label,
        "color": colour,
    }


def layout(robots: int = ROBOTS) -> dict[str, Any]:
    topics: dict[str, Any] = {
        "/map": {"visible": True, "colorMode": "map", "alpha": 1.0},
        "/coverage/counts": {"visible": False},
    }
    for i in range(robots):
        colour = HEX[i % len(HEX)]
        topics[f"/robot_{i}/scan"] = {
            "visible": True,
            "pointSize": 4,
            "colorMode": "flat",
            "flatColor": colour,
        }
        topics[f"/robot_{i}/plan"] = {
            "visible": True,
            "lineWidth": 0.06,
            "gradient": [colour, colour],
        }
        topics[f"/robot_{i}/odom"] = {"visible": False}
    three_d = {
        "followTf": "map",
        "followMode": "follow-none",
        "cameraState": {
            "perspective": False,
            "distance": 30,
            "phi": 0,
            "thetaOffset": 0,
            "targetOffset": [10, 10, 0],
            "target": [0, 0, 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.5,
            "far": 5000,
        },
        "scene": {"transforms": {"showLabel": True, "axisScale": 1.5}},
        "transforms": {},
        "topics": topics,
        "layers": {
            "grid": {
                "visible": True,
                "layerId": "foxglove.Grid",
                "frameId": "map",
                "size": 40,
                "divisions": 40,
                "position": [0, 0, -0.01],
                "rotation": [0, 0, 0],
                "color": "#24242480",
            }
        },
        "publish": {"type": "point"},
        "imageMode": {},
    }
    return {
        "configById": {
            _3D: three_d,
            _IMAGE: {"imageMode": {"imageTopic": "/coverage/heatmap"}, "topics": {}},
            _PLOT: {
                "paths": [
                    _metric("cpr", "CPR (k)", "#2ca02c"),
                    _metric("coverage_k1", "coverage, k = 1", "#1f77b4"),
                ],
                "minYValue": 0,
                "maxYValue": 1,
                "showLegend": True,
                "legendDisplay": "floating",
                "xAxisVal": "timestamp",
                "isSynced": True,
            },
        },
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": {
            "first": _3D,
            "second": {
                "first": _IMAGE,
                "second": _PLOT,
                "direction": "column",
                "splitPercentage": 55,
            },
            "direction": "row",
            "splitPercentage": 62,
        },
    }


def text() -> str:
    return json.dumps(layout(), indent=2) + "\n"


if __name__ == "__main__":
    print(text(), end="")
