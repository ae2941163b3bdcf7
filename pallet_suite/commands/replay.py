"""`pallet replay DEMO.hdf5`: replay a recorded robosuite demo headless (states or actions)."""
from __future__ import annotations

import json

import click

from pallet_suite.commands.options import FiniteRange


@click.command()
@click.argument("demo", type=click.Path(dir_okay=False))
@click.option("--mode", type=click.Choice(["states", "actions"]), default="actions", show_default=True,
              help="Set the recorded states, or step the recorded actions and compare states.")
@click.option("--video", type=click.Path(dir_okay=False), default=None, help="Write an mp4 of the replay.")
@click.option("--camera", default="cellview", show_default=True,
              help="Video camera: cellview (robot, pallet and buffer) or a robosuite camera (frontview, birdview...).")
@click.option("--video-size", nargs=2, type=click.IntRange(16, 1280), default=(640, 480), show_default=True,
              metavar="W H", help="Video frame size in pixels.")
@click.option("--fps", type=FiniteRange(min=0.5, max=60), default=10.0, show_default=True,
              help="Video frames per second (real-time playback).")
@click.option("--verbose", is_flag=True, help="Show robosuite's own log messages.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def replay(demo: str, mode: str, video: str | None, camera: str, video_size: tuple[int, int], fps: float,
           verbose: bool, as_json: bool) -> None:
    """Replay DEMO.hdf5 (robosuite's demo layout, e.g. from `pallet deploy --record`) without a window."""
    from pallet_suite.arm.deploy import VideoSettings
    from pallet_suite.arm.replay import replay_demo
    from pallet_suite.commands.inputs import reading
    from pallet_suite.commands.paths import output_file
    from pallet_suite.commands.streams import stdout_to_stderr

    output_file(video, "--video", (".mp4",))
    settings = VideoSettings(camera=camera, width=video_size[0], height=video_size[1], fps=fps)
    if video:
        click.echo(settings.cost_note(), err=True)
    with stdout_to_stderr(as_json), reading(demo, "robosuite demo"):
        report = replay_demo(demo, mode=mode, video=video, video_settings=settings, progress=not as_json,
                             verbose=verbose)
    if as_json:
        click.echo(json.dumps(report, indent=2))
        return
    for entry in report["demos"]:
        click.echo(f"{entry['demo']:12s} steps {entry['steps']:6d}  max state error {entry['max_state_error']:.3g}")
