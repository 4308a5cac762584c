function m = panda_model()
% What the course loads from panda.mat (a toolbox rigidBodyTree Octave cannot read): the
% joint origins of the Franka Panda URDF (franka_description, panda_arm), link0 to link7.
  h = pi / 2;
  m.franka.xyz = [0 0 0.333; 0 0 0; 0 -0.316 0; 0.0825 0 0; -0.0825 0.384 0; 0 0 0; 0.088 0 0];
  m.franka.rpy = [0 0 0; -h 0 0; h 0 0; h 0 0; -h 0 0; h 0 0; h 0 0];
end
