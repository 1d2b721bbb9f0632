"""Recording, replay and inspection of runs (issue 13): MCAP files with an exact channel per block
and Foxglove viewer channels, a recorder role, a replay role and the ``avsn-record`` /
``avsn-replay`` commands. A composing layer: it imports ``avsn.runtime`` (and sim/perception
contracts), and nothing below it imports this package. docs/record.md describes it."""
