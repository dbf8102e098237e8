# fisherposer CLI (added below)
