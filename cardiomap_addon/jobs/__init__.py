"""What operators hand off: frame requests, the frame cache, the modal worker, poll reasons."""
