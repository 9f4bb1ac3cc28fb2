"""Fleet mission upload, download, verify and clear over MAVLink; the ``zsp`` command line."""
