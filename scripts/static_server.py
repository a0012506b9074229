#!/usr/bin/env python3
"""Serves a built page (trunk's dist/) on one loopback address, for scripts/serve.sh.

    python3 scripts/static_server.py DIR HOST PORT

Python's standard library only. Every answer carries `Cache-Control: no-cache`, so a reload
sees files that a later build added or replaced (the WebGPU worker, built after the page is
served); .wasm goes out as application/wasm (streaming compilation needs it). Requests are not
logged; errors are.
"""
import functools
import http.server
import sys


class Handler(http.server.SimpleHTTPRequestHandler):
    extensions_map = {
        **http.server.SimpleHTTPRequestHandler.extensions_map,
        ".wasm": "application/wasm",
        ".js": "text/javascript",
        ".biseld": "application/octet-stream",
    }

    def end_headers(self):
        self.send_header("Cache-Control", "no-cache")
        super().end_headers()

    def log_message(self, fmt, *args):
        pass

    def log_error(self, fmt, *args):
        sys.stderr.write("[server] " + (fmt % args) + "\n")


def main():
    if len(sys.argv) != 4:
        sys.exit("usage: static_server.py DIR HOST PORT")
    directory, host, port = sys.argv[1], sys.argv[2], int(sys.argv[3])
    handler = functools.partial(Handler, directory=directory)
    with http.server.ThreadingHTTPServer((host, port), handler) as httpd:
        httpd.serve_forever()


if __name__ == "__main__":
    main()
