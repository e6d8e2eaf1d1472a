"""An attacker's packer for the station tests: pymavlink with a chosen key and signing time stamp."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink2

from fleetform.station.protocol import LinkKey, signing_time


def raw_mav(key: LinkKey | None, system: int, component: int, stamp: int | None = None):
    """A pymavlink packer signing with ``key`` (None: unsigned) from time stamp ``stamp`` (default now)."""
    mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
    if key is not None:
        mav.signing.secret_key = key.secret
        mav.signing.link_id = key.link_id
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = signing_time() if stamp is None else stamp
    return mav
