function T = getTransform(model, q, frame)
% Octave stand-in for the Robotics System Toolbox call the course makes:
% pose of `frame` (only 'panda_link7') in the arm base, from the Franka URDF joint origins.
  if ~strcmp(frame, 'panda_link7')
    error('golden shim: only panda_link7 is modelled');
  end
  [T, ~] = panda_chain(model, q(1:7));
end
