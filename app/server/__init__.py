"""The server and its plumbing: what serves the lab to many tabs at once, not what one tab shows.

The ``wmr-lab`` command line (:mod:`.cli`), the viser server that opens a session per tab
(:mod:`.lab`), the page around viser's client (:mod:`.page`, its ``page_assets/`` and the static
files, :mod:`.static_files`), the cap on each socket's unsent bytes (:mod:`.sockets`), the work
viser 1.1.1 repeats for nothing (:mod:`.viser_speedups`), the shared simulation pool and the run
worker process (:mod:`.worker`, :mod:`.run_process`), the memory trimming after a tab closes
(:mod:`.trimmer`) and the server's CPU told by what its threads do (:mod:`.thread_cpu`). A change
to how the lab starts, accepts clients or shares its cores belongs here.
"""
