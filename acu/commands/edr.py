"""``acu edr read|show``: download an EDR image over UDS, and the CDR-style report of an image."""

from __future__ import annotations

import json

from acu.edr_report import html_report, image_report, text_report
from can_replay.bus import add_bus_arguments, bus_config, open_bus
from can_replay.uds import download_image


def register(sub) -> None:
    p = sub.add_parser("edr", help="event data recorder: download (UDS over ISO-TP) and report")
    edr = p.add_subparsers(dest="edr_command", required=True, metavar="ACTION")
    r = edr.add_parser("read", help="download the EDR image from a module on the bus")
    add_bus_arguments(r)
    r.add_argument("--out", required=True, metavar="IMAGE")
    r.set_defaults(func=run_read)
    s = edr.add_parser("show", help="report of an EDR image")
    s.add_argument("image")
    s.add_argument("--json", action="store_true")
    s.add_argument("--html", metavar="FILE")
    s.set_defaults(func=run_show)


def run_read(args) -> int:
    bus = open_bus(**bus_config(args))
    try:
        info = download_image(bus, args.out)
    finally:
        bus.shutdown()
    print(json.dumps(info))
    return 0


def run_show(args) -> int:
    rep = image_report(args.image)
    if args.html:
        html_report(rep, args.html)
    if args.json:
        print(json.dumps(rep, indent=1))
    else:
        print(text_report(rep))
        if args.html:
            print(f"\nHTML report written to {args.html}")
    return 0
