"""What a run leaves behind: the MCAP log (Foxglove), the plots and the run report."""
