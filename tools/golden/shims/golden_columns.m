function c = golden_columns()
% Column names of the golden record, in order (see SimulationLogger.updateDualArm).
  c = {'tick', 'phase'};
  c = [c, names('ql', 7), names('qr', 7), names('qdl', 7), names('qdr', 7)];
  c = [c, names('qdl_nc', 7), names('qdr_nc', 7)];
  c = [c, names('xrefl', 6), names('xrefr', 6), names('xcoopl', 6), names('xcoopr', 6)];
  c = [c, {'mu_a', 'mu_b'}, names('objl', 3), names('objr', 3)];
  c = [c, names('tooll', 3), names('toolr', 3)];
end

function n = names(prefix, k)
  n = arrayfun(@(i) sprintf('%s%d', prefix, i), 1:k, 'UniformOutput', false);
end
