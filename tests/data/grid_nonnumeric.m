function mpc = grid_nonnumeric
% a malformed case: bus 2 has a non-numeric load
mpc.baseMVA = 100;
mpc.bus = [
	1	3	0	0	0	0	1	1	0	230	1	1.1	0.9;
	2	1	fifty	0	0	0	1	1	0	230	1	1.1	0.9;
	3	1	50	0	0	0	1	1	0	230	1	1.1	0.9;
];
mpc.gen = [
	1	100	0	100	-100	1	100	1	200	0;
];
mpc.branch = [
	1	2	0	0.1	0	100	100	100	0	0	1;
	2	3	0	0.1	0	100	100	100	0	0	1;
];
