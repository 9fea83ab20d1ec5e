# expect: is not a problem file: none of its 4 top-level keys is a section of the format
root:*:20228:0:99999:7:::
daemon:*:20228:0:99999:7:::
bin:*:20228:0:99999:7:::
sys:*:20228:0:99999:7:::
