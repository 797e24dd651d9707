"""The live loop: a running simulator's telemetry in, the rig's set-points out (``pp3rss serve``).

Uses the cueing (the online classical washout, the causal limiter, the workspace), the compiled
kinematics and dynamics, and is used by the CLI.  Layout:

- :mod:`~pp3rss.serve.protocol`: the set-point and control datagrams (robot-model.md, "Live
  loop"), encoders and decoders;
- :mod:`~pp3rss.serve.config`: the ``[serve]`` table (rate, park pose, stale and fade times,
  ramps, telemetry plausibility) beside the cueing tables;
- :mod:`~pp3rss.serve.telemetry`: telemetry validated at the boundary (OutSim packets through
  ``record``'s reader, or a vehicle file replayed in real time);
- :mod:`~pp3rss.serve.loop`: the fixed-rate loop, its state machine and its safety layer
  (:class:`~pp3rss.serve.loop.Server`).

Examples
--------
>>> from pp3rss.serve.protocol import encode_control, decode_control
>>> decode_control(encode_control("start"))
1
"""
from __future__ import annotations


def serve(robot, cue_cfg, serve_cfg, setpoints, telemetry=None, replay=None, control=None,
          start=False, duration=None, log=None, messages=None, on_ready=None, opts=0,
          frame="world", install_signals=True, plant=None, controller="ctc", text=None):
    """Run the live loop until it has parked after a signal or ``duration`` [s]; returns its
    statistics (:meth:`pp3rss.serve.loop.Server.stats`).

    robot : :class:`~pp3rss.Robot` with the stroke, speed and accel limits; cue_cfg, serve_cfg :
    :func:`pp3rss.serve.config.load`; setpoints : (host, port) of the receiver; telemetry :
    (host, port) to receive OutSim packets on (``opts``, ``frame`` as ``pp3rss record``), or
    replay : a :class:`~pp3rss.cueing.vehicle.VehicleMotion` streamed in real time; control :
    (host, port) to listen on for control datagrams; start : start at once; log : path of the
    tick log; messages : callable for progress lines; on_ready(server) : called once the
    sockets are bound, before the first tick; plant : a :class:`~pp3rss.Robot` to simulate the
    rig with (test mode without hardware), under ``controller`` ("ctc" or "pd", as ``pp3rss
    track``); text : the destination of the text output for DIY controllers
    (:func:`pp3rss.serve.text.parse_destination`; template ``serve.text``).
    """
    from .loop import Server
    from .telemetry import OutSimInput, ReplayInput
    if (telemetry is None) == (replay is None):
        from ..errors import Pp3rssError
        raise Pp3rssError("serve needs one telemetry source: --telemetry outsim:HOST:PORT or "
                          "--replay VEHICLE.csv")
    tel = (ReplayInput(replay, serve_cfg) if replay is not None
           else OutSimInput(telemetry[0], telemetry[1], serve_cfg, opts=opts, frame=frame))
    try:
        server = Server(robot, cue_cfg, serve_cfg, tel, setpoints, control=control, start=start,
                        duration=duration, log=log, messages=messages, plant=plant,
                        controller=controller, text=text)
    except BaseException:
        tel.close()
        raise
    if on_ready is not None:
        try:
            on_ready(server)
        except BaseException:
            server.close()
            raise
    return server.run(install_signals=install_signals)
