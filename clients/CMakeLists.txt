# epivol and epivol-client
