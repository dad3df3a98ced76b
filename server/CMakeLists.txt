# epivold: added by the daemon work
