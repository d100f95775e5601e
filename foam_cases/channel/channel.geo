// Straight rectangular channel (square duct) for cfpd_foam, SI units (m).
// x: flow direction, 0 (inlet) .. Lx (outlet); y: width 0 .. W; z: height 0 .. H
// (the floor is z = 0; gravity is -z).
//
// Parameters (override on the command line, e.g. gmsh -3 -setnumber h 6.6e-5 channel.geo):
//   Lx, W, H  channel length, width, height [m]
//   h         uniform target tet edge length [m]
//             (coarse 1.0e-4 -> ~47k tets, medium 6.6e-5 -> ~150k, fine 3.6e-5 -> ~1e6;
//              the Allrun -res option picks these, -h sets any value)
SetFactory("OpenCASCADE");

DefineConstant[ Lx = {10e-3, Name "Parameters/Lx: length [m]"} ];
DefineConstant[ W  = {1e-3,  Name "Parameters/W: width (y) [m]"} ];
DefineConstant[ H  = {1e-3,  Name "Parameters/H: height (z) [m]"} ];
DefineConstant[ h  = {1.0e-4, Name "Parameters/h: mesh size [m]"} ];

Box(1) = {0, 0, 0,  Lx, W, H};

// the end faces are picked by bounding box; the four side walls are the rest
eps = 1e-3*h;
inl()  = Surface In BoundingBox {   -eps, -eps, -eps,     eps, W+eps, H+eps};
outl() = Surface In BoundingBox {Lx-eps, -eps, -eps,  Lx+eps, W+eps, H+eps};
wal()  = Boundary{ Volume{1}; };
wal() -= inl();
wal() -= outl();

Physical Surface("inlet")  = inl();
Physical Surface("outlet") = outl();
Physical Surface("walls")  = wal();
Physical Volume("fluid")   = {1};

// uniform size h everywhere
Mesh.MeshSizeMin = h;
Mesh.MeshSizeMax = h;
Mesh.MeshSizeFromCurvature = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.Algorithm = 6;      // 2D: Frontal-Delaunay
Mesh.Algorithm3D = 1;    // 3D: Delaunay
Mesh.Optimize = 1;
