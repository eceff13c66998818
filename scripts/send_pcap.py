#!/usr/bin/python3
"""Sends the UDP payloads of a capture to a host and port at their recorded pace: a stand-in
sensor for `lidar-denoise run` (live socket path, kernel receive timestamps).

    scripts/send_pcap.py pcaps/snowy_vlp32c.pcap --to 127.0.0.1:2368 [--port 2368] [--loops 3]

Classic pcap (microsecond or nanosecond), Ethernet or Linux cooked (SLL) link types, IPv4 UDP
datagrams that are not fragmented (Velodyne; Ouster lidar packets are IP fragments in captures
and are skipped with a count). Each loop sends the capture again from its start, as a sensor
that restarts would: its clock goes back at the seam.
"""
import argparse
import socket
import struct
import sys
import time


def datagrams(path, port):
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < 24:
        raise SystemExit(f"send_pcap: {path}: not a pcap file")
    magic = data[:4]
    formats = {b"\xd4\xc3\xb2\xa1": ("<", 1e-6), b"\xa1\xb2\xc3\xd4": (">", 1e-6),
               b"\x4d\x3c\xb2\xa1": ("<", 1e-9), b"\xa1\xb2\x3c\x4d": (">", 1e-9)}
    if magic not in formats:
        raise SystemExit(f"send_pcap: {path}: not a classic pcap file (pcapng is not read here)")
    endian, unit = formats[magic]
    linktype = struct.unpack(endian + "I", data[20:24])[0]
    link_header = {1: 14, 113: 16}.get(linktype)
    if link_header is None:
        raise SystemExit(f"send_pcap: {path}: link type {linktype} not supported")
    out, skipped, at = [], 0, 24
    while at + 16 <= len(data):
        sec, frac, incl, _ = struct.unpack(endian + "IIII", data[at:at + 16])
        frame = data[at + 16:at + 16 + incl]
        at += 16 + incl
        ip = frame[link_header:]
        if len(ip) < 20 or ip[0] >> 4 != 4 or ip[9] != 17:
            continue
        if struct.unpack(">H", ip[6:8])[0] & 0x3FFF:  # more fragments or an offset
            skipped += 1
            continue
        udp = ip[(ip[0] & 0x0F) * 4:]
        if len(udp) < 8 or (port and struct.unpack(">H", udp[2:4])[0] != port):
            continue
        out.append((sec + frac * unit, udp[8:struct.unpack(">H", udp[4:6])[0]]))
    return out, skipped


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pcap")
    parser.add_argument("--to", default="127.0.0.1:2368", help="HOST:PORT to send to")
    parser.add_argument("--port", type=int, default=0, help="only datagrams to this port")
    parser.add_argument("--loops", type=int, default=1, help="times to send the capture")
    args = parser.parse_args()
    host, _, to_port = args.to.rpartition(":")
    packets, skipped = datagrams(args.pcap, args.port)
    if not packets:
        raise SystemExit(f"send_pcap: {args.pcap}: no unfragmented UDP datagrams to send")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent = 0
    for _ in range(args.loops):
        start, first = time.monotonic(), packets[0][0]
        for stamp, payload in packets:
            delay = start + (stamp - first) - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            sock.sendto(payload, (host, int(to_port)))
            sent += 1
    print(f"sent {sent} datagrams ({len(packets)} per loop, {args.loops} loops"
          f"{f', {skipped} fragments skipped' if skipped else ''}) to {args.to}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
