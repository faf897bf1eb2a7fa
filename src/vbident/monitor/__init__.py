"""Traffic monitoring at scale: many recorded crossings ("events") identified in bulk."""
