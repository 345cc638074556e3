"""Output writers and readers: VTK particle snapshots (ParaView), probe CSVs, run-directory JSON."""
