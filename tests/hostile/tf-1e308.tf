# the value span overflows a double
-1e308 0 0
1e308 1 1
