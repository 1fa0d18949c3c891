"""Work handed off by operators: the frame requests, the frame cache, the modal worker."""
