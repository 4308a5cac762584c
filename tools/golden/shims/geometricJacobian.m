function J = geometricJacobian(model, q, frame)
% Octave stand-in for the Robotics System Toolbox call: geometric Jacobian of `frame`
% (only 'panda_link7') in the arm base, rows [w; v], one column per configuration entry
% (the two finger joints give zero columns, as in the toolbox).
  if ~strcmp(frame, 'panda_link7')
    error('golden shim: only panda_link7 is modelled');
  end
  [T, frames] = panda_chain(model, q(1:7));
  p = T(1:3, 4);
  J = zeros(6, numel(q));
  for i = 1:7
    z = frames{i}(1:3, 3);
    o = frames{i}(1:3, 4);
    J(1:3, i) = z;
    J(4:6, i) = cross(z, p - o);
  end
end
