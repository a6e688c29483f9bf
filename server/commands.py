"""`tankside serve`, `tankside db upgrade` and `tankside client ...` (the service's commands)."""

from __future__ import annotations

import argparse
import json
import sys

from controller.commands.options import add_config_option
from controller.errors import UsageError
from controller.modes import Mode


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="run the service: REST API, live stream, panel and the tank controller")
    _service_options(p)
    p.add_argument("--host", help="address to listen on (default 127.0.0.1; any other needs --token)")
    p.add_argument("--port", type=int, help="port (default 8000)")
    p.add_argument("--tank", help="sim (default), sim-manual (prompts wait for the API, as on a real tank) or real")
    p.add_argument("--tanks", metavar="NAME,NAME", help="serve only these tank records (one room of several on one "
                   "database; default: every record)")
    p.add_argument("--sim-speed", type=float, metavar="X", help="simulated trials run X times real time")
    p.add_argument("--token", help="bearer token every changing request must carry (visible in `ps`: prefer "
                   "TANKSIDE_TOKEN or --token-file)")
    p.add_argument("--token-file", metavar="FILE", help="read the token from FILE's first line (or TANKSIDE_TOKEN_FILE)")
    p.add_argument("--reads-need-token", action=argparse.BooleanOptionalAction, default=None,
                   help="reads, track files and the live stream need the token too (default: yes beyond loopback)")
    p.add_argument("--allowed-host", action="append", metavar="NAME",
                   help="a host name to answer to besides IP addresses and localhost (repeatable)")
    p.add_argument("--allowed-origin", action="append", metavar="ORIGIN",
                   help="a web origin besides the service's own that may change data (repeatable)")
    p.add_argument("--telemetry-hz", type=float, metavar="HZ",
                   help="live telemetry messages per second of wall time, at most (default 25)")
    add_config_option(p)
    # the real tank (--tank real; controller.hardware, docs/hardware.md)
    p.add_argument("--camera", metavar="SOURCE", help="real tank: camera device index (0, 1 ...), video file or stream URL")
    p.add_argument("--tank-corners", metavar="X,Y;X,Y;X,Y;X,Y",
                   help="real tank: the tank's corners in px, clockwise from the top-left of the image")
    p.add_argument("--robot-udp", metavar="HOST:PORT", help="real tank: the robot's UDP address")
    p.add_argument("--background", metavar="IMAGE", help="real tank: image of the empty tank (default: median of start-up frames)")
    # the 3-D viewer (server/viewer/scene.py)
    p.add_argument("--viewer-port", type=int, metavar="PORT", help="viser's port on 127.0.0.1; browsers use /viewer/ of the service (default 8081; 0: any free port)")
    p.add_argument("--no-viewer", action="store_true", help="do not serve the 3-D view (the panel works without it)")
    p.add_argument("--log-level", default="info", choices=("critical", "error", "warning", "info", "debug"))
    from controller.commands.options import add_leader_option

    add_leader_option(p)  # plug-in leaders not installed (docs/leaders.md); the trial workers inherit them
    p.set_defaults(func=run_serve)

    p = sub.add_parser("db", help="the service's database (migrations)")
    dsub = p.add_subparsers(dest="db_command", metavar="ACTION")
    u = dsub.add_parser("upgrade", help="apply the migrations (creates the database if needed)")
    _service_options(u)
    u.add_argument("--revision", default="head", help="target revision (default head)")
    u.set_defaults(func=run_db_upgrade)
    c = dsub.add_parser("current", help="print the database's migration revision")
    _service_options(c)
    c.set_defaults(func=run_db_current)
    p.set_defaults(func=lambda a: _help(p))

    p = sub.add_parser("client", help="talk to a running service (scripts, CI): queue, start, wait, results")
    p.add_argument("--url", default=None, help="service URL (default TANKSIDE_URL or http://127.0.0.1:8000)")
    p.add_argument("--token", default=None, help="bearer token (default TANKSIDE_TOKEN)")
    csub = p.add_subparsers(dest="client_command", metavar="ACTION")
    _client_commands(csub)
    p.set_defaults(func=lambda a: _help(p))


def _help(p: argparse.ArgumentParser) -> int:
    p.print_help()
    return 0


def _service_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--db", metavar="URL", help="SQLAlchemy database URL (default: SQLite file in the data folder)")
    p.add_argument("--data", metavar="DIR", help="data folder for the database and the tracks (default ./tankside-data)")


def _settings(args: argparse.Namespace, **extra):
    from server.settings import Settings, SettingsError

    try:
        given = {"db_url": args.db, "data_dir": args.data, **extra}  # options given override the environment
        values = {**_env_defaults(), **{k: v for k, v in given.items() if v is not None}}
        return Settings.build(**values).check()
    except SettingsError as err:
        raise UsageError(str(err)) from None


def _env_defaults() -> dict:
    from server.settings import Settings, SettingsError

    try:
        return Settings.from_env().model_dump(exclude_defaults=True)
    except SettingsError as err:
        raise UsageError(f"environment: {err}") from None


def run_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from server import db
    from server.app import create_app
    from server.settings import SettingsError
    from controller.commands.options import load_leaders

    load_leaders(args)  # a --leader that does not import, or two leaders with one name: one line, exit 2
    settings = _settings(args, host=args.host, port=args.port, tank=args.tank, sim_speed=args.sim_speed,
                         token=args.token, token_file=args.token_file, reads_need_token=args.reads_need_token,
                         allowed_hosts=",".join(args.allowed_host) if args.allowed_host else None,
                         allowed_origins=",".join(args.allowed_origin) if args.allowed_origin else None,
                         config_path=args.config, telemetry_hz=args.telemetry_hz,
                         viewer=False if args.no_viewer else None, viewer_port=args.viewer_port,
                         camera=args.camera, tank_corners=args.tank_corners, robot_udp=args.robot_udp,
                         background=args.background, tanks=args.tanks)
    settings.controller_config()  # a bad configuration is a one-line error before anything starts
    try:
        settings.check_data_folder()  # a read-only data folder: one line naming it
    except SettingsError as err:
        raise UsageError(str(err)) from None
    try:  # an unreachable database: one line and exit 2, before anything starts
        db.check_reachable(settings.database_url)
    except ConnectionError as err:
        raise UsageError(str(err)) from None
    from server import malloc_arenas
    from server.memory_debug import install_from_environment

    malloc_arenas.limit_arenas()  # before the service's threads: at most 2 malloc arenas (server/malloc_arenas.py)

    install_from_environment()  # TANKSIDE_TRACEMALLOC_DIR: tracemalloc snapshots on SIGUSR1 (debugging)
    app = create_app(settings)
    sock = listening_socket(settings.host, settings.port)
    port = sock.getsockname()[1]  # (--port 0: any free port)
    tank = (f"tank real: camera {settings.camera}, robot {settings.robot_udp}" if settings.tank == "real"
            else f"tank {settings.tank}, sim speed {settings.sim_speed:g}")
    print(f"tankside: serving on http://{_url_host(settings.host)}:{port} ({tank}, data {settings.data_dir})",
          file=sys.stderr)
    config = uvicorn.Config(app, host=settings.host, port=port, log_level=args.log_level,
                            ws="websockets-sansio")
    uvicorn.Server(config).run(sockets=[sock])
    return 0


# Send buffer of every connection (accepted sockets inherit it from the listening one). The kernel's
# default grows to 4 MB: minutes of stale telemetry for a stalled WebSocket client before the hub's
# drop-oldest queue even sees it. 128 KiB (the kernel doubles it) is a few seconds' worth.
SEND_BUFFER_BYTES = 128 * 1024


def listening_socket(host: str, port: int):
    import socket

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # proto IPPROTO_TCP: asyncio sets TCP_NODELAY only on such sockets (else Nagle + delayed ACKs
    # add 40 ms to every response)
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
    try:
        sock.bind((host, port))
    except OSError as err:
        sock.close()
        raise UsageError(f"cannot listen on {host}:{port}: {err.strerror or err}") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def run_db_upgrade(args: argparse.Namespace) -> int:
    from server import db

    settings = _settings(args)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    try:
        db.upgrade(settings.database_url, args.revision)
    except Exception as err:  # noqa: BLE001 - a database that cannot be reached or migrated
        raise UsageError(f"cannot migrate {_safe_url(settings.database_url)}: {str(err).splitlines()[0]}") from None
    print(f"database {_safe_url(settings.database_url)} at revision {db.current_revision(settings.database_url)}")
    return 0


def run_db_current(args: argparse.Namespace) -> int:
    from server import db

    settings = _settings(args)
    print(db.current_revision(settings.database_url) or "(empty: run `tankside db upgrade`)")
    return 0


def _safe_url(url: str) -> str:
    from sqlalchemy.engine import make_url

    return make_url(url).render_as_string(hide_password=True)


# ------------------------------------------------------------------------------------------- client
def _client_commands(csub: argparse._SubParsersAction) -> None:
    def add(name, help_, fn, *arguments):
        p = csub.add_parser(name, help=help_)
        for flags, kw in arguments:
            p.add_argument(*flags, **kw)
        p.set_defaults(func=lambda a, fn=fn: _client_run(a, fn))
        return p

    add("health", "is the service up", lambda c, a: c.health())
    add("live", "the current state (GET /api/live)", lambda c, a: c.live())
    add("fish-add", "register a fish", lambda c, a: c.register_fish(
        a.tag, **_only(holding_tank=a.holding_tank, sex=a.sex, arrived_on=a.arrived_on, notes=a.notes)),
        (["tag"], {}), (["--holding-tank"], {}), (["--sex"], {"choices": ("female", "male", "unknown")}),
        (["--arrived-on"], {"metavar": "YYYY-MM-DD"}), (["--notes"], {}))
    add("fish", "list fish", lambda c, a: c.list_fish(due=True if a.due else None),
        (["--due"], {"action": "store_true", "help": "only the fish due (never tested, not queued)"}))
    add("body-size", "enter a fish's standard length (mm)", lambda c, a: c.add_body_size(a.fish_id, a.mm),
        (["fish_id"], {"type": int}), (["mm"], {"type": float}))
    add("experiment-add", "create an experiment", lambda c, a: c.create_experiment(
        a.name, a.control_mode, **_only(trial_duration_s=a.trial_duration_s, first_mode=a.first_mode)),
        (["name"], {}), (["--control-mode"], {"required": True, "choices": (Mode.FIXED, Mode.RANDOM, Mode.INVERSE)}),
        (["--trial-duration-s"], {"type": float}), (["--first-mode"], {}))
    add("experiment", "show an experiment with its trial counts", lambda c, a: c.experiment(a.experiment_id),
        (["experiment_id"], {"type": int}))
    add("queue", "queue trials: one (next fish due or --fish), or --count N",
        lambda c, a: (c.queue_batch(a.experiment_id, count=a.count) if a.count
                      else c.queue_trial(a.experiment_id, a.fish)),
        (["experiment_id"], {"type": int}), (["--fish"], {"type": int, "metavar": "FISH_ID"}),
        (["--count"], {"type": int}))
    add("trials", "list trials in queue order", lambda c, a: c.trials(status=a.status, experiment_id=a.experiment),
        (["--status"], {}), (["--experiment"], {"type": int}))
    add("trial", "show a trial", lambda c, a: c.trial(a.trial_id), (["trial_id"], {"type": int}))
    add("start", "start a queued trial (on --tank NAME, default: the default tank)",
        lambda c, a: c.start(a.trial_id, a.tank), (["trial_id"], {"type": int}), (["--tank"], {}))
    add("tanks", "list the tanks and their state", lambda c, a: c.tanks())
    add("estop", "emergency stop: the tank's robot holds at once, its trial ends as stopped",
        lambda c, a: c.estop(a.tank), (["tank"], {"nargs": "?", "default": "default"}))
    add("stop", "end the running trial early (data kept)", lambda c, a: c.stop(a.trial_id),
        (["trial_id"], {"type": int}))
    add("abort", "abort a trial", lambda c, a: c.abort(a.trial_id), (["trial_id"], {"type": int}))
    add("ack", "acknowledge a prompt (door_opened, lid_removed, box_removed)",
        lambda c, a: c.acknowledge(a.trial_id, a.kind), (["trial_id"], {"type": int}),
        (["kind"], {"choices": ("door_opened", "lid_removed", "box_removed")}))
    add("note", "add a note to a trial", lambda c, a: c.note(a.trial_id, a.text),
        (["trial_id"], {"type": int}), (["text"], {}))
    add("wait", "wait until a trial has ended and print it", lambda c, a: c.wait(a.trial_id, timeout_s=a.timeout),
        (["trial_id"], {"type": int}), (["--timeout"], {"type": float, "default": 3600.0}))
    add("results", "print a trial's summary (docs/method.md §8)", lambda c, a: c.results(a.trial_id),
        (["trial_id"], {"type": int}))
    add("track", "download a trial's track file", lambda c, a: str(c.download_track(a.trial_id, a.output)),
        (["trial_id"], {"type": int}), (["-o", "--output"], {"required": True, "metavar": "FILE"}))
    add("stream", "print live messages as JSON lines", lambda c, a: _stream(c, a),
        (["--count"], {"type": int, "default": None}), (["--timeout"], {"type": float, "default": None}))


def _only(**kw) -> dict:
    return {k: v for k, v in kw.items() if v is not None}


def _stream(c, a) -> None:
    for msg in c.stream(max_messages=a.count, timeout_s=a.timeout):
        print(json.dumps(msg), flush=True)


def _client_run(args: argparse.Namespace, fn) -> int:
    import os

    from server.client import ClientError, TanksideClient

    url = args.url or os.environ.get("TANKSIDE_URL") or "http://127.0.0.1:8000"
    token = args.token or os.environ.get("TANKSIDE_TOKEN") or None
    with TanksideClient(url, token=token) as c:
        try:
            out = fn(c, args)
        except ClientError as err:
            raise UsageError(str(err)) from None
        except TimeoutError as err:
            raise UsageError(str(err)) from None
    if out is not None:
        print(json.dumps(out, indent=2) if not isinstance(out, str) else out)
    return 0
