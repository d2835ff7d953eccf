"""Safe reading and parsing of the files a system is made of: SSP, OSP, zip archives, YAML with lines, expressions."""
