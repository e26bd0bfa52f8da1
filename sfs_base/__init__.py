"""sfs_base — what every sfs-cam package stands on: the errors, typed records, atomic file
writing and JSON, and the named tolerances. It imports no other sfs-cam package."""
