"""Per-arm 6D reachability and capability maps, and their fusion (Sundaram et al., section IV)."""
