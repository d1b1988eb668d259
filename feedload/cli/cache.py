"""``feedload cache``: the solve cache."""

from __future__ import annotations

import click

from feedload.cli.group import main


@main.group()
def cache():
    """The solve cache: every guide's branch set, kept so that it is solved once."""


@cache.command("info")
def cache_info():
    """Where the cache is, and how many entries it holds."""
    from feedload.io.cache import BranchCache
    info = BranchCache().info()
    click.echo(f"{info['directory']}: {info['entries']} entries, "
               f"{info['bytes'] / 1e6:.3g} MB")


@cache.command("clear")
def cache_clear():
    """Remove every cache entry."""
    from feedload.io.cache import BranchCache
    store = BranchCache()
    click.echo(f"removed {store.clear()} entries from {store.directory}")
