"""The live web dashboard and the runs viewer (``pneumo-bench dashboard``; docs/dashboard.md).

A view of the record stream like the MQTT view: :class:`bench.dashboard.hub.DashboardHub` subscribes to it
(or to MQTT), :mod:`bench.dashboard.protocol` turns its boards into websocket frames, and
:mod:`bench.dashboard.app` serves the page (``static/``, uPlot vendored with its licence). Starlette and
uvicorn come with the ``dashboard`` extra (``pip install 'pneumo-hil[dashboard]'``).
"""
