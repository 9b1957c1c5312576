"""What joins a plant and a controller: cases, offline closed loops, compare, sweep, reproduce."""
